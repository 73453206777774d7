"""Process defaults flexmech sets unless the user chose otherwise; imported first by
``flexmech/__init__``, so that they are in place before NumPy and Numba read them (no effect
if either was imported first; then set the variables in the environment).

``OPENBLAS_NUM_THREADS=1`` / ``MKL_NUM_THREADS=1``: flexmech's matrices are small
(n <= ~130): a threaded BLAS only adds synchronisation, and when the cores are shared (pytest
workers, parameter sweeps, several runs at once) its spinning threads make small kernels
10-100 times slower. Measured on the 2-core CI machine under load: ``scipy.linalg.expm`` of a
28x28 matrix 0.05 ms with one thread against 7.8 ms with two, ``solve_discrete_are`` 3.0 ms
against 16.9 ms; tests/control on two pytest workers 13.4 s against 19.5 s.

``NUMBA_OPT=1``: Numba re-optimizes every callee's code again in each caller, so the kernels'
first compilation is dominated by LLVM's optimization passes. Measured on the first
``flexmech simulate --controller noc-lqg --backend compiled`` in a fresh cache (load ~1):
44.9 s at Numba's default level 3, 32.8 s at 1 (30.3 s at 0); the compiled closed loop then
runs 2 s in 0.107 s at level 1 against 0.131 s at 3 (nonlinear predictor) and 0.061 against
0.056 s (linear), the four-bar right-hand side 2.96 against 3.28 us: the loops are scalar
code that level 1 already optimizes. Level 0 runs 20 times slower.
"""

import os

for _variable, _value in (("OPENBLAS_NUM_THREADS", "1"), ("MKL_NUM_THREADS", "1"),
                          ("NUMBA_OPT", "1")):
    os.environ.setdefault(_variable, _value)
