"""Hardware side of the rehab console: device nodes, protocol, plants and rig profiles."""

import os as _os

# One BLAS thread per process, set before NumPy loads (every backend and device
# process imports this package first). The matrices here are small (a 7x7 Kalman
# step, a 3x3 leg): OpenBLAS's threads made a leg fit 5 times slower (11.3 s
# against 2.4 s for one 5 s record) and spun on the cores the control loops need.
# A value set by the user is kept.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_name, "1")
