"""Generic time integrators: :mod:`flexmech.integrators.dopri5` (adaptive Dormand-Prince 5(4),
compiled), :mod:`flexmech.integrators.etdrk4` (exponential ETDRK4 and its operators, NumPy and
compiled) and :mod:`flexmech.integrators.rk4` (classical RK4, NumPy). They know no mechanism: a
model hands them its right-hand side (module notes of :mod:`flexmech.integrators.dopri5`; the
four-bar's in :mod:`flexmech.mechanisms.fourbar.terms`)."""
