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
