"""Experiments: a plant, its sensors, a controller and the metrics composed into one run.

* :mod:`flexmech.experiments.fourbar_loop`: the four-bar's closed loop (Secs. 7.2-7.5) from
  typed options (:func:`~flexmech.experiments.fourbar_loop.run_fourbar_loop`);
* :mod:`flexmech.experiments.fourbar_config`: those options from a validated configuration
  (:func:`~flexmech.experiments.fourbar_config.run_from_config`).

Above the simulation layer (the drivers it composes) and below the studies (which run it).
The choices below are defined here, in a module that imports nothing, so that the command line
can list them without loading the experiments.
"""

#: The controllers of the closed loop (``simulation.controller``, ``--controller``).
CONTROLLERS = ("noc-lqg", "pid")
#: The plants ``simulation.plant`` may name
#: (:func:`flexmech.experiments.fourbar_config.plant_from_config`).
PLANTS = ("flexmech", "design", "exudyn-ancf")
#: The open loop's crank drives (``--drive``): the spin-up profile prescribed, or the torque
#: that drives the rigid counterpart through it applied (Sec. 7.5.1).
DRIVES = ("prescribed", "rigid-torque")
