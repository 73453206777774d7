"""See a run: the deformed mechanism rebuilt from a result folder, animated, and reported.

The package follows compute-then-plot:

* :mod:`.recorded` reads a result folder of ``flexmech simulate --out`` (``config.toml``,
  ``summary.json``, ``fourbar.nc``) into a :class:`~.recorded.RecordedRun`, checking every
  file first;
* :mod:`.shapes` rebuilds the deformed links from the recorded elastic coordinates with the
  library's own loop closure (:func:`flexmech.mechanisms.fourbar.kinematics.configuration`)
  and shape functions (:meth:`flexmech.mechanisms.links.LinkModel.local_positions`), and
  exaggerates the deflection for display;
* :mod:`.animation` draws those shapes with matplotlib and returns the figure or animation;
* :mod:`.report` writes one self-contained HTML page (plotly, inlined) with the run's
  provenance, metrics, time series and an animation with play/pause and a time slider.

Only the plot modules import matplotlib or plotly, and only when called.
"""

from flexmech.viz.recorded import RecordedRun, read_result
from flexmech.viz.shapes import MechanismShapes, deformed_shapes, exaggerated, shapes_of_run

__all__ = ["MechanismShapes", "RecordedRun", "deformed_shapes", "exaggerated", "read_result",
           "shapes_of_run"]
