"""``objao bench <study>``: one subcommand per study, each with its own options
and explicit defaults (a default can also be given by hand)."""
import argparse
import re

from . import (animation, aomap, cell_model, compare, cost_floor, hbao, hierarchy_error,
               profile, rigid_scene, simd, study)

__all__ = ["STUDIES", "add_arguments", "run_from_args", "main"]

# each study module: COMMAND, HELP, add_arguments(parser), run(args)
STUDIES = (compare, study, hierarchy_error, cost_floor, profile, animation, rigid_scene, hbao,
           simd, aomap, cell_model)


def add_arguments(parser):
    """The studies as subcommands of ``parser`` (one must be named)."""
    sub = parser.add_subparsers(dest="study", metavar="STUDY")
    sub.required = True
    for module in STUDIES:
        p = sub.add_parser(module.COMMAND, help=module.HELP,
                           description=_plain(module.__doc__ or module.HELP))
        module.add_arguments(p)
        p.set_defaults(bench_run=module.run)
    return sub


def _plain(docstring):
    """A module's docstring as plain text for ``--help``: no reST roles or quotes."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", docstring.strip())
    return text.replace("``", "")


def run_from_args(args):
    """Run the study that ``args`` (from a parser given :func:`add_arguments`) names."""
    args.bench_run(args)
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m objao.bench", description="objao's studies: every speed or accuracy "
                                                  "claim, reproducible in one command.")
    add_arguments(parser)
    return run_from_args(parser.parse_args(argv))
