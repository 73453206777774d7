"""The rotating beam's design model as a python-control StateSpace: poles and LQ margins.

The state space of Sec. 5.1 (hub torque in, tip angle out) exported with `to_control()`,
its open-loop poles, and the loop transfer K (sI - A)^-1 B of the LQ design of eq. (5.35),
broken at the plant input. An LQ loop has a return difference |1 + L(jw)| >= 1 at every
frequency (Kalman 1964), hence a phase margin of at least 60 degrees and a gain margin from
1/2 to infinity (Safonov and Athans 1977); python-control measures both here.
"""

import numpy as np

import control
import flexmech as fm

system = fm.RotatingBeamSystem.from_preset("cho1995-rotating-beam")
plant = system.state_space().to_control()
print(plant.input_labels, "->", plant.output_labels)
poles = plant.poles()
print("open-loop poles [rad/s]:", np.sort_complex(poles).round(2))

design = system.lq_design()
print("LQ gain (eq. 5.35):", design.gain.round(4))
loop = control.ss(plant.A, plant.B, design.gain.reshape(1, -1), 0)
_, phase_margin, _, _ = control.margin(loop)
omega = np.logspace(-2, 5, 2000)                                       # [rad/s]
return_difference = np.abs(1 + loop(1j * omega).ravel())
print(f"LQ loop: phase margin {phase_margin:.1f} deg, "
      f"min |1 + L(jw)| = {return_difference.min():.4f}")
print("closed-loop poles:", np.sort_complex(np.linalg.eigvals(plant.A - plant.B @ loop.C)).round(2))
assert phase_margin >= 60.0 and return_difference.min() >= 1 - 1e-6
