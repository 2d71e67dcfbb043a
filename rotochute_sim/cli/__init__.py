"""The `rotochute` command line: one module per subcommand, each a thin shell over the library."""

import os as _os

# One BLAS thread unless the user sets it: the model's arrays are small (3x3 rotations, a few thousand samples),
# so BLAS threads gain nothing and their spinning takes the cores parallel_map's workers run on (measured: a fit
# on 1 worker 31.2 s wall, 35.8 CPU s with OpenBLAS's default threads; 29.1 s, 28.9 CPU s with one). Set before
# numpy is imported, so this process and every worker it starts inherit it.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")
