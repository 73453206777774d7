"""One BLAS thread unless the user chose otherwise; imported first by ``flexmech/__init__``.

It must run before NumPy loads its BLAS (it has no effect if NumPy was imported first; then
set ``OPENBLAS_NUM_THREADS=1`` in the environment). flexmech's matrices are small
(n <= ~130): a threaded BLAS only adds synchronisation, and when the cores are shared (pytest
workers, parameter sweeps, several runs at once) its spinning threads make small kernels
10-100 times slower. Measured on the 2-core CI machine under load: ``scipy.linalg.expm`` of a
28x28 matrix 0.05 ms with one thread against 7.8 ms with two, ``solve_discrete_are`` 3.0 ms
against 16.9 ms; tests/control on two pytest workers 13.4 s against 19.5 s.
"""

import os

for _variable in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
