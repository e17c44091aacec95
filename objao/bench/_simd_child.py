"""The child process of ``objao bench simd``: compiles the lane kernels in a
fresh numba cache and prints their instruction counts (see :mod:`.simd`)."""
import sys

from .simd import child_main

if __name__ == "__main__":
    raise SystemExit(child_main(sys.argv[1:]))
