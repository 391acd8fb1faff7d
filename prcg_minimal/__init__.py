"""prcg-minimal: Parallelized Reverse Curriculum Generation from scratch (see README.md)."""
import os

# One BLAS thread a process, as one torch thread (every entry point sets torch's): numpy's OpenBLAS would thread
# the rollouts' (lanes, 256) x (256, 256) products, and beside another busy process on a 2-core machine its
# threads wait on each other. An environment variable, so it holds where this package loads before numpy (the
# command line); the Makefile and tests/conftest.py set it for everything they run.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")
