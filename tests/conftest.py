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


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


# Property tests: a fixed, derandomised budget in CI (HYPOTHESIS_PROFILE=ci is the
# default), a larger random one on request (HYPOTHESIS_PROFILE=long).
try:
    from hypothesis import HealthCheck, settings

    settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.register_profile("long", max_examples=500, deadline=None,
                              suppress_health_check=[HealthCheck.too_slow])
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
except ImportError:  # pragma: no cover
    pass
