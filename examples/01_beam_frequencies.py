"""Natural frequencies of a clamped-free beam: cubic splines against the Euler-Bernoulli values.

The spline discretization (Sec. 2.4) with 5, 9 and 17 nodes converges to the closed form
w_r = (beta_r L)^2 sqrt(EI / (m L^4)), beta_r L the roots of cos z cosh z = -1.
"""

import flexmech as fm
from flexmech.beams import eigenvalues

# The beam of Table 5.1: 1 m of aluminium, 0.6697 kg/m, EI = 14.8535 N m^2.
beam = fm.BeamProperties(length=1.0, mass_per_length=0.6697, flexural_rigidity=14.8535)
exact = eigenvalues("clamped-free", 3) ** 2 * beam.frequency_scale      # [rad/s]
print("Euler-Bernoulli [rad/s]:", " ".join(f"{w:9.3f}" for w in exact))
for nodes in (5, 9, 17):
    spline = fm.CubicSplineBeam(beam, "clamped-free", nodes)
    w = spline.frequencies()[:3]
    errors = " ".join(f"{e:+.1e}" for e in (w - exact) / exact)
    print(f"{nodes:2d} nodes     [rad/s]:", " ".join(f"{x:9.3f}" for x in w), " error", errors)
    assert abs(w[0] - exact[0]) < 1e-3 * exact[0]     # the first mode to 0.1 % from 5 nodes

# The rotating beam of the same preset: hub + beam frequencies (the hub pins the root).
system = fm.RotatingBeamSystem.from_preset("cho1995-rotating-beam",
                                           overrides={"discretization.nodes": 9})
print("hub + beam, 9 nodes [rad/s]:", " ".join(f"{w:.2f}" for w in system.model.frequencies()[:3]))
