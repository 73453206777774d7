"""Change a link's properties and discretization, add and move strain gauges.

Every field of a preset can be overridden by its dotted path (the `--set` paths of the
command line); each is checked when the system is built, so a typo fails here, not in a run.
"""

import math

import flexmech as fm
from flexmech.control.digital import resonances
from flexmech.control.noc_lqg import linear_model

preset = fm.FourBarSystem.from_preset("cho1995-fourbar")
system = preset.with_overrides({
    "coupler.flexural_rigidity": 4.5,                    # EI [N m^2], softer than Table 7.1
    "coupler.nodes": [0.0, 0.15, 0.3585, 0.55, 0.7169],  # node abscissae [m] instead of a count
    "rocker.nodes": 9,                                   # 9 equally spaced nodes
    # A third gauge: the rocker's quarter span (node 2 of 0..8); the others at the midspans.
    "sensors.gauge_links": ["coupler", "rocker", "rocker"],
    "sensors.gauge_nodes": [2, 4, 2],
    # The plant's gauges sit 5 mm distal of where the design model has them.
    "plant.error.gauge_position": 0.005,
})
print(preset)
print(system)
print("coupler nodes [m]:", system.model.fourbar.beams[1].x)
print("gauges:", [gauge.name for gauge in system.sensors.gauges])
for name, candidate in (("preset", preset), ("changed", system)):
    w = resonances(linear_model(candidate.model, 0.0)[0])          # [rad/s], crank at 0 rad
    print(f"{name}: highest design-model resonance at theta2 = 0: {w[-1] / (2 * math.pi):.1f} Hz")

# The rotating beam: normal modes instead of splines, a strain gauge output at 0.1 m.
beam = fm.RotatingBeamSystem.from_preset(
    "cho1995-rotating-beam", overrides={"discretization.method": "modes",
                                        "discretization.modes": 6,
                                        "sensors.strain_gauges": [0.1]})
print(beam, "outputs:", beam.state_space().output_names)

try:
    preset.with_overrides({"sensors.gauge_nodes": [2, 9]})
except fm.ConfigError as error:
    print("refused:", error)
