import os

os.environ.setdefault("MPLBACKEND", "Agg")
# the one-line compile notice (vsmpc.kernel_cache.compiling_notice) would land in whichever test first
# compiles a kernel in a fresh CI cache; tests/test_kernel_cache.py checks it with the variable removed
os.environ.setdefault("VSMPC_QUIET_COMPILE", "1")
