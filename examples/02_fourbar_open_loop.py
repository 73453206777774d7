"""The flexible four-bar of Table 7.1 driven open loop: the crank spun up to 2.4166 rad/s.

The crank angle is prescribed (spin-up over 0.5 s, then constant speed) and the model returns
the torque that drives it and the links' vibration. The result is an xarray Dataset, the one
`flexmech simulate --drive prescribed --out DIR` writes as fourbar.nc.
"""

import flexmech as fm

system = fm.FourBarSystem.from_preset("cho1995-fourbar", overrides={"coupler.nodes": 7})
run = fm.simulate(system, duration=1.0, spin_up_time=0.5, crank_speed=2.4166)

midspan = run["coupler_curvature"].sel(coupler_node=0.7169 / 2, method="nearest")
print(f"coupler nodes [m]: {run['coupler_node'].values.round(4)}")
print(f"peak crank torque: {abs(run['crank_torque']).max().item():.4f} "
      f"{run['crank_torque'].attrs['units']}")
print(f"peak coupler midspan curvature: {abs(midspan).max().item():.5f} "
      f"{run['coupler_curvature'].attrs['units']}")
print(f"largest loop-closure residual: {run['loop_residual'].max().item():.1e} m")
# The loop closes to rounding at every output time (ERLS kinematics, Ch. 3).
assert run["loop_residual"].max() < 1e-9
