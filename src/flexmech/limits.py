"""Upper limits on problem sizes, checked before anything is computed.

Every limit is a size beyond which a run would not give a trustworthy answer in reasonable
time and memory on a workstation; a request above one is refused with a
:class:`~flexmech.errors.ConfigError` naming the field, the limit, the value and what to do.
The reasons (measured on one core of a 2-core x86-64 machine):

* :data:`MAX_SPLINE_NODES` = 1000 supporting points a beam. The lowest frequencies of the
  clamped-free and pinned-pinned spline beams match the closed forms to 3e-11 up to 1000 nodes
  (:func:`flexmech.beams.natural_frequencies`), but the shape tables take ~200 n^2 bytes
  (200 MB at 1000 nodes) and each eigen-solve is O(n^3), ~30 s at 1000 nodes.
* :data:`MAX_MODES` = 500 normal modes (the shapes are mass-orthonormal to 4e-14 at 400
  modes): the modal quadrature holds 48 x modes^2 values (96 MB at 500 modes).
* :data:`MAX_DESIGN_COORDINATES` = 200 elastic coordinates of a model whose LQ gain and Kalman
  filter are designed (``design``, ``sampling``): each Riccati solve is O((2n)^3), 35 s at 200
  nodes; and the undamped Kalman design of the rotating beam already fails, honestly, beyond
  ~35 nodes.
* :data:`MAX_SIMULATED_NODES` = 65 nodes a link of a simulated four-bar or spinning beam
  (16 x the highest resonance of the 17-node truth plant): an explicit integrator's step is
  held to ~1/(3 w_max) with ``w_max ~ (n - 1)^2``, so one simulated second of a 65-node
  four-bar is ~6e5 steps of a 190-coordinate model.
* :data:`MAX_SAMPLES` = 1e6 stored samples of a run (5000 s at 200 Hz) and
  :data:`MAX_RESULT_BYTES` = 1 GB of stored states (``samples x states x 8`` bytes).
* :data:`MAX_STEPS` = 1e8 fixed integrator steps of a run (``samples x substeps``).
* :data:`MAX_TABLE_POINTS` = 3600 gain-schedule or operator-table angles (a tenth of a
  degree; the defaults are 36 and 72), and :data:`MAX_RESULT_BYTES` for the operator tables
  (``points x 7 x states^2 x 8`` bytes).
"""

from __future__ import annotations

from flexmech.errors import field_error

MAX_SPLINE_NODES = 1000
MAX_MODES = 500
MAX_DESIGN_COORDINATES = 200
MAX_SIMULATED_NODES = 65
MAX_SAMPLES = 1_000_000
MAX_STEPS = 100_000_000
MAX_TABLE_POINTS = 3600
MAX_RESULT_BYTES = 1_000_000_000


def count_problem(field: str, value: object, count: float, limit: float, what: str,
                  fix: str) -> list[str]:
    """``[problem]`` if ``count > limit``; ``value`` is the field's own value, ``what`` the
    counted quantity ("stored samples")."""
    if count > limit:
        gives = "" if count == value else f"; it gives {count:.4g}"
        return [field_error(field, f"must give at most {limit:.4g} {what} (flexmech.limits)"
                            f"{gives}", value, fix)]
    return []


def samples_problems(field: str, duration: object, step: object, states: int,
                     fix: str) -> list[str]:
    """Stored samples ``duration / step`` and their memory ``samples x states x 8`` bytes
    against :data:`MAX_SAMPLES` and :data:`MAX_RESULT_BYTES` (nothing if the inputs are not
    positive numbers: their own checks report those)."""
    try:
        samples = float(duration) / float(step)
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        return []
    if not samples > 0:
        return []
    return (count_problem(field, duration, samples, MAX_SAMPLES, "stored samples", fix)
            or count_problem(field, duration, samples * states * 8.0, MAX_RESULT_BYTES,
                             f"bytes of stored states ({states} a sample)", fix))
