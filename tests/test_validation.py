"""The option checks of objao.validation, and that every entry point uses them:
the same bad value gives the same error, whichever function it was given to."""
import os

import numpy as np
import pytest
import trimesh

import objao
from objao import validation
from objao.errors import InvalidOptionError
from conftest import DATA

KNIGHT = os.path.join(DATA, "knight.off")


@pytest.fixture(scope="module")
def box():
    m = trimesh.creation.box()
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.mark.parametrize("check,args,words", [
    (validation.check_positive_int, ("rays", 0), "rays must be a positive integer, got 0"),
    (validation.check_positive_int, ("rays", True), "got True"),
    (validation.check_positive_int, ("rays", 2.0), "got 2.0"),
    (validation.check_seed, (-1,), "seed must be an integer >= 0"),
    (validation.check_distance, ("max_distance", "far"), "max_distance must be a positive number"),
    (validation.check_distance, ("max_distance", float("inf")), "positive finite number"),
    (validation.check_distance, ("opening_eps", None, False), "opening_eps must be"),
    (validation.check_offset, (-1e-3,), "offset must be a finite number >= 0"),
    (validation.check_visibility, ("all",), "unknown visibility 'all'"),
    (validation.check_falloff, ("linear", 1.0), "unknown falloff 'linear'"),
    (validation.check_flag, ("bent_normals", 1), "bent_normals must be True or False, got 1"),
    (validation.check_bent, (True, "exact", "sum"), "bent normals come from the hemisphere"),
    (validation.check_cull, (True, "exact", "cells"), "cull_hidden works on the hierarchy"),
    (validation.check_transform, (np.eye(3),), "4 x 4 matrix, got shape (3, 3)"),
    (validation.check_transform, (np.diag([2.0, 1, 1, 1]),), "rotation and a translation"),
    (validation.check_choice, ("normals", "flat", ("auto", "angle")),
     "normals must be one of auto, angle, got 'flat'"),
])
def test_each_check_names_the_problem(check, args, words):
    with pytest.raises(InvalidOptionError) as info:
        check(*args)
    assert words in str(info.value)
    assert isinstance(info.value, ValueError)


def test_checks_normalise_what_they_accept():
    assert validation.check_positive_int("n", np.int32(3)) == 3
    assert type(validation.check_positive_int("n", np.int32(3))) is int
    assert validation.check_distance("d", "2.5") == 2.5
    assert validation.check_distance("d", None) is None
    assert validation.check_offset(0) == 0.0
    assert validation.check_flag("f", np.bool_(True)) is True
    assert validation.check_falloff("quadratic", None) == validation.check_falloff("step", None)
    assert validation.check_falloff("quadratic", 1.0) != validation.check_falloff("step", 1.0)
    settings = validation.checked_solver_settings(falloff="quadratic", max_distance=2)
    assert settings["max_distance"] == 2.0 and settings["opening_eps"] == objao.DEFAULT_OPENING_EPS
    np.testing.assert_array_equal(validation.check_transform(np.eye(4).tolist()), np.eye(4))


def _message(call):
    with pytest.raises(InvalidOptionError) as info:
        call()
    return str(info.value)


def test_every_entry_point_gives_the_same_error(box, tmp_path):
    v, f = box
    bad_flag = [
        lambda: objao.ambient_occlusion(v, f, bent_normals="yes"),
        lambda: objao.HierarchicalAO(v, f).solve(bent_normals="yes"),
        lambda: objao.Scene().solve(bent_normals="yes"),
        lambda: objao.solve_frames(v, f, [v], bent_normals="yes"),
        lambda: objao.bake_file(KNIGHT, tmp_path / "k.ply", bent_normals="yes"),
        lambda: objao.bake_files([KNIGHT], tmp_path / "out", bent_normals="yes"),
    ]
    messages = {_message(call) for call in bad_flag}
    assert messages == {"bent_normals must be True or False, got 'yes'"}
    bad_eps = [
        lambda: objao.ambient_occlusion(v, f, opening_eps=-1),
        lambda: objao.HierarchicalAO(v, f, opening_eps=-1),
        lambda: objao.Scene(opening_eps=-1),
        lambda: objao.solve_frames(v, f, [v], opening_eps=-1),
    ]
    assert {_message(call) for call in bad_eps} == {
        "opening_eps must be a positive finite number, got -1"}
    bad_cull = [
        lambda: objao.ambient_occlusion(v, f, visibility="sum", cull_hidden=True),
        lambda: objao.HierarchicalAO(v, f, visibility="sum", cull_hidden=True),
        lambda: objao.solve_frames(v, f, [v], visibility="sum", cull_hidden=True),
    ]
    assert len({_message(call) for call in bad_cull}) == 1
    assert _message(lambda: objao.Scene(cull_hidden="no")) == \
        "cull_hidden must be True or False, got 'no'"
    bad_normals = [
        lambda: objao.bake_file(KNIGHT, tmp_path / "k.ply", normals="flat"),
        lambda: objao.bake_files([KNIGHT], tmp_path / "out", normals="flat"),
    ]
    assert {_message(call) for call in bad_normals} == {
        "normals must be one of auto, angle, area, got 'flat'"}
    scene = objao.Scene()
    rigid = scene.add(v, f, motion="rigid")
    assert _message(lambda: scene.update(rigid, transform=np.eye(3))) == \
        _message(lambda: scene.add(v, f, motion="rigid", transform=np.eye(3)))
    assert not (tmp_path / "out").exists() and not (tmp_path / "k.ply").exists()
