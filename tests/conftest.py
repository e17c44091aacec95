import os

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data")
SHARED_MESHES = os.path.normpath(os.path.join(ROOT, "..", "shared", "meshes"))


def shared_mesh(name):
    """Path of a shared mesh and its reference AO; skips when ../shared is absent."""
    path = os.path.join(SHARED_MESHES, name)
    ref = os.path.join(SHARED_MESHES, "gt", name + ".cos.npy")
    if not (os.path.exists(path) and os.path.exists(ref)):
        pytest.skip(f"../shared/meshes/{name} is not available here")
    return path, ref


def elephant_clip():
    """The shared skinned clip: rest vertices, faces, weights, bone matrices
    and its reference frames' AO (an npz by ``frame_NNN``); skips when
    ../shared is absent."""
    clip = os.path.join(SHARED_MESHES, "elephant-anim.npz")
    gt = os.path.join(SHARED_MESHES, "gt", "elephant-anim.cos.npz")
    if not (os.path.exists(clip) and os.path.exists(gt)):
        pytest.skip("../shared/meshes/elephant-anim.npz is not available here")
    c = np.load(clip)
    return c["rest_vertices"], c["faces"], c["weights"], c["bone_matrices"], np.load(gt)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


# Property tests: a fixed, derandomised budget in CI (HYPOTHESIS_PROFILE=ci is the
# default), a larger random one nightly (HYPOTHESIS_PROFILE=long), and for the
# mutation check (tests/mutants.py) the CI examples without shrinking: a
# mutant needs to fail, not a minimal example of how.
try:
    from hypothesis import HealthCheck, Phase, settings

    settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("long", max_examples=500, deadline=None,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("mutants", max_examples=40, deadline=None, derandomize=True,
                              suppress_health_check=[HealthCheck.too_slow],
                              phases=[Phase.explicit, Phase.generate])
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
except ImportError:  # pragma: no cover
    pass


def pytest_configure(config):
    # the mutation check runs the tests against a patched copy of the package:
    # make sure that copy is what the tests import
    expected = os.environ.get("OBJAO_EXPECT_PACKAGE")
    if expected:
        import objao
        if not os.path.abspath(objao.__file__).startswith(os.path.abspath(expected)):
            raise pytest.UsageError(f"objao imported from {objao.__file__}, not {expected}")
