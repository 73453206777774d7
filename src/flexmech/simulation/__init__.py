"""Running models in time: sensors, trajectories, the open-loop runs and the sampled-data loops.

Backends (:data:`BACKENDS`, the one list every entry point and the ``--backend`` flag use):
``"plain"`` integrates with SciPy's ``solve_ivp`` or NumPy steps, accepts any Python function
(a torque law, a crank motion) and is the reference; ``"compiled"`` runs the Numba kernels
(DOPRI5 or ETDRK4 of :mod:`flexmech.integrators`), the same numbers to the integration
tolerance, 30-300 times faster after the kernels are compiled. Which is the default depends on
what the entry point accepts: the closed loop (:func:`flexmech.experiments.fourbar_loop.run_fourbar_loop`,
the preset's ``simulation.backend``) defaults to ``"compiled"``; the open loop
(:func:`flexmech.simulation.open_loop.simulate`) to ``"plain"``, because its compiled backend
takes only a prescribed spin-up crank motion (``flexmech simulate`` picks ``"compiled"`` for
that drive itself).
"""

#: The backends of the simulation entry points (module notes).
BACKENDS = ("plain", "compiled")
