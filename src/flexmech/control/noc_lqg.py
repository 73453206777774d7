"""The NOC-based LQG controller of the flexible four-bar (Cho 1995, Fig. 6.1, Secs. 6.2-6.3).

Structure of Fig. 6.1 and Sec. 7.2, per sample ``t_k = k T``:

1. the reference motion ``x_r = [theta2_r, 0, theta2_r_dot, 0]`` (rigid-body crank trajectory,
   undeformed links: "the performance of its rigid-link counterpart", Sec. 6.1), or with
   ``reference_deflection = "quasi-static"`` ``x_r = [theta2_r, q_s, theta2_r_dot, q_s_dot]``,
   the deflection the reference motion's own inertial loads impose (see below);
2. the generalized forces ``w = w_r - L (xhat - x_r)`` on the decoupled coordinates (eq. 6.22);
3. the NOC filter ``tau = p^T N(xhat)^T w`` (eq. 6.3), ``N`` evaluated at the *estimated*
   state at every sample (the inner loop of Fig. 6.1);
4. an Euler-form Kalman predictor (eq. 6.10) produces ``xhat`` for the next sample.

What the thesis leaves open, and what is done here (each a control engineer's choice; the
consequences are measured in ``tests/control/test_noc_lqg.py`` and the Ch. 7 studies):

* **Design model: the decoupled equations linearized about rest and projected by the NOC.**
  Linearizing eq. (4.46) about zero deflection and zero speed drops the Coriolis term
  ("by virtue of eq. 4.44", Sec. 6.2): ``M0 Z_ddot + D0 Z_dot + K0 Z = w`` with block-diagonal
  ``M0, D0, K0`` (eq. 6.1). The 15 decoupled coordinates of the Table 7.1 linkage are not
  independent and most of ``w`` are constraint forces that no controller can command, so the
  design uses ``Z_dot = N_r v`` and premultiplies by ``N_r^T`` (which removes the constraint
  forces, eq. 4.60): ``M'' v_dot + D'' v + K'' phi = p tau``, ``M'' = N_r^T M0 N_r``,
  ``K'' = diag(0, Omega)`` -- exactly :meth:`FourBarModel.linearized_jacobian` at the reference
  configuration. The single-input LQ gain ``k`` designed on it is the thesis' ``L`` restricted
  to the force vectors the motor can produce: ``L = p_Z k`` (``p_Z`` the unit vector of the
  crank's ``theta2`` in ``Z``), whose NOC filtering is ``p^T N^T p_Z k = k`` because the
  ``theta2`` row of ``N`` is ``[1, 0, ..., 0]``. Designing ``L`` on the 15-input decoupled
  system and keeping only the crank component of ``N^T w`` (the literal reading) would apply a
  gain that was never designed for the one-input plant: no stability or optimality would
  carry over, so it is not offered.
* **Linearization point: the reference configuration, gain-scheduled.** The crank's
  generalized inertia ``M''_11`` of the Table 7.1 linkage varies 25-fold over a turn
  (0.007 to 0.177 kg m^2), so one frozen design cannot be right everywhere. The design is
  repeated at ``schedule_points`` equally spaced crank angles (precomputed) and the Euler-form
  matrices and gains are interpolated linearly in the reference crank angle at run time
  (``schedule_points = 1`` freezes the design at the initial angle).
* **Feedforward through the NOC filter.** ``w_r = M(Z_r) Z_r_ddot + h(Z_r, Z_r_dot)`` are the
  decoupled forces of the rigid reference motion (constraint forces included). Filtered with
  ``N`` at the reference they give the rigid inverse-dynamics torque (the constraint forces
  drop out, eq. 4.60; checked against :class:`~flexmech.mechanisms.fourbar.rigid.RigidFourBar`
  in the tests); filtered with ``N(xhat)`` they give the torque that does the same virtual work
  along the crank motion of the mechanism where it actually is. Their elastic components have
  no actuator and are dropped.
* **Estimator: the scheduled Euler-form Kalman gain, the nonlinear model between samples.**
  The gains ``H_e`` come from the Euler-form Kalman design (eqs. 6.5-6.16) on the linear model
  above. The thesis propagates the estimate with that linear model. But the reference (rigid
  links) is not a solution of the flexible equations -- the inertial loads bend the coupler and
  rocker -- and once the loop has suppressed the vibration the residual curvatures are of the
  order of the linearization's own error (the load changes with the crank speed error, the
  dropped velocity terms), so the linear predictor leaves a bias of the size of the signal
  (measured: 15 times larger curvature and 18 times larger curvature-rate estimate errors
  than the nonlinear predictor, 3-node links at 200 Hz, tests/experiments/test_fourbar_loop.py).
  ``estimator="nonlinear"`` (default) therefore integrates the coupled equations (4.67) over
  the sample under the held torque (``Phi_T``, classical RK4 with ``h w_max <= 0.5``)::

      xhat_{k+1} = Phi_T(xhat_k, u_k) + T H_e (y_k - C xhat_k),

  which for a linear plant is eq. (6.10) exactly (``Phi_T(x, u) = x + T (A_e x + B_e u)``
  under ZOH): a constant-gain extended Kalman predictor. ``estimator="linear"`` keeps
  the thesis' linear predictor on the deviation ``e = x - x_r``, with the reference's elastic
  load ``c_k = f(x_r, tau_r) - x_r_dot`` as a known input::

      e_{k+1} = e_k + T (A_e e_k + E_e (B (u_k - tau_r,k) + c_k) + H_e (y_k - C xhat_k)).

  Either way ``u_k`` is clipped at the actuator limit the controller is told about, so the
  estimator sees the torque the motor really applied.
* **The filter's torque disturbance acts on the rigid-body mode.** The thesis' process noise
  enters through the actuator's column ``B = [0; M''^-1 p]``, which claims a white torque that
  drives every elastic mode up to the Nyquist frequency as hard as the rigid body. The Riccati
  solution then has the filter chase the gauges' reading of modes 1-6 with gains fitted to the
  design model's exact frequencies, and a plant whose frequencies are 1-10 % off is unstable.
  The torque disturbances of a rig (friction, motor ripple, a feedforward that misjudges the
  inertia) are slow against the 14.6 Hz first mode: they accelerate the linkage as a rigid body
  and bend it only quasi-statically. ``torque_noise_input = "rigid-body"`` (default) projects the
  disturbance on the rigid-body mode, ``e_0 / M''_00`` (:func:`process_noise_input`);
  ``"actuator"`` keeps the thesis' column. See *Robustness to parameter errors* below.

* **Reference state: the quasi-static deflection, not zero (``reference_deflection``).** With
  the thesis' undeformed reference the curvature gains regulate the coupler and rocker towards
  straight, against the bending the inertial loads of the motion itself require and no
  controller holding the speed can remove; the feedback then spends torque on it, which costs
  speed tracking and excites vibration. ``"quasi-static"`` puts the design model's
  :meth:`FourBarModel.quasi_static_deflection` ``q_s(theta2_r)`` at the set speed into ``x_r``
  (tabulated at the scheduling angles and between them, :func:`table_points`, scaled by
  ``(theta2_r_dot / W)^2`` at other speeds, :meth:`NocLqgController.reference_deflection`),
  with its rate ``dq_s/dtheta2 theta2_r_dot``.
  The feedforward stays the rigid motion's; the linear predictor's drift ``c`` is evaluated at
  the deformed reference. Measured (5-node design, 200 Hz, 2.4166 rad/s step, RMS after 1 s;
  compiled loop, ETDRK4 x 4 plant; "vibration" is the midspan curvature less the quasi-static
  one, :func:`flexmech.experiments.fourbar_loop.vibration_metrics`)::

      plant, run    reference     speed error RMS / max  midspan coupler / rocker  vibration c. / r.  saturated
                                  [rad/s]                [1/m]                     [1/m]
      truth, 6 s    quasi-static  0.031 / 0.172          0.00610 / 0.00595         0.00077 / 0.00097  0.25 %
                    zero          0.200 / 1.017          0.00721 / 0.00772         0.00353 / 0.00476  0.08 %
                    (PID)         0.039 / 0.15           0.00734 / 0.00789         0.00418 / 0.00534
      truth, 10 s   quasi-static  0.028 / 0.172          0.00569 / 0.00546         0.00071 / 0.00088  0.15 %
                    zero          0.183 / 1.017          0.00668 / 0.00707         0.00321 / 0.00434  0.05 %
                    (PID)         0.039 / 0.153          0.00686 / 0.00734         0.00391 / 0.00505  0.50 %
      design, 6 s   quasi-static  0.015 / 0.062          0.00642 / 0.00596         0.00060 / 0.00057  0.25 %
                    zero          0.182 / 0.863          0.00746 / 0.00710         0.00331 / 0.00356  0.25 %
                    (PID)         0.052 / 0.251          0.01227 / 0.01042         0.01052 / 0.00860  0.83 %
      design, 10 s  quasi-static  0.014 / 0.062          0.00598 / 0.00547         0.00054 / 0.00051  0.15 %
                    zero          0.167 / 0.863          0.00691 / 0.00651         0.00302 / 0.00325  0.15 %

  (Truth plant: the preset's 17-node, chord-shortening, 0.5 % damped ``[plant]``. Saturation
  only in the start-up step: the same 1-3 samples in the 6 and 10 s runs.) So the speed error
  falls six-fold, the vibration four- to six-fold, and the NOC-LQG beats the PID on every
  number; the midspan RMS falls to within 4-6 % of the quasi-static part. The preset uses it;
  :class:`NocLqgOptions` keeps the thesis' ``"zero"`` as its default (the numbers below and
  in the Ch. 7 studies that predate the option were measured with it).

What the scheme achieves (Table 7.1 linkage, 2.4166 rad/s step from rest, encoder + midspan
gauges; numbers from the Ch. 7 studies and tests/experiments/test_fourbar_loop.py, measured with
``reference_deflection = "zero"``):

* 5-node links at the thesis' 200 Hz -- slower than twice the 130-143 Hz third modes, flagged
  before the run, yet every frozen design is stable -- the loop holds the speed (RMS error
  after 1 s about 6 % of the set speed, the "doublet" notch at the high-inertia configuration
  near theta2 = 6.2 rad about 0.9 rad/s) and keeps the midspan curvatures at the level the
  rigid motion itself forces (about 0.006 1/m RMS, the quasi-static bending of a prescribed
  rigid motion): essentially no free vibration is left.
* The curvature-rate estimate (issue 5: error RMS over signal RMS of all curvature-rate
  coordinates after 1 s below 10 %, encoder + two midspan gauges). The table and the three
  points after it were measured with the torque disturbance through the actuator
  (``torque_noise_input = "actuator"``, the design before the robustness change); with the
  default rigid-body input the issue's setup gives 0.183 (midspan rates 0.106 / 0.117; 10 s,
  5-node design model as plant; 0.169 over the 3.8 s of the table), the matched filter 0.149
  (0.057 / 0.108), and the preset's filter now meets 10 % on 3-node links (0.074 against 0.132)
  and with quarter-point gauges at 500 Hz (0.097 against 0.508). With the actuator input it
  misses with the preset's settings and is met with three changes together.
  Measured over one turn after 1 s (3.8 s runs, seed 0 unless a range over seeds is given; the
  rate of the midspan curvature of coupler / rocker in the last column;
  tests/experiments/test_fourbar_loop.py, study fig7.6)::

      setup (5-node links unless stated)                        all rates     midspan rates
      issue's: midspan gauges, 200 Hz, torque_noise = 1e-6      0.711         0.467 / 0.442
        the same over the 5 s of the fig7.6 run                 0.768         0.516 / 0.483
      midspan, 500 Hz                                           0.826         0.460 / 0.542
      midspan, gauges 10 x quieter (2e-5 1/m)                   0.622         0.154 / 0.156
      quarter + midspan gauges (4), 500 Hz                      0.508         0.488 / 0.517
      all interior nodes (6 gauges), 1 kHz, 10 x quieter        0.121         0.085 / 0.101
      filter matched (torque_noise = 0), midspan, 200 Hz        0.111-0.150   0.053 / 0.152
      matched, midspan, 500 Hz (6 seeds)                        0.083-0.123   0.057 / 0.053
      matched, quarter + midspan, 200 Hz (3 seeds)              0.099-0.117   0.043 / 0.119
      matched, midspan + rocker quarter (3 gauges), 500 Hz (4)  0.076-0.093   0.051 / 0.086
      matched, quarter + midspan, 500 Hz (10 seeds)             0.059-0.088   0.045 / 0.083
      matched, quarter + midspan, 1 kHz (6 seeds)               0.057-0.085   0.042 / 0.040
      3-node links, issue's setup                               0.132         0.127 / 0.138
      3-node links, matched filter (3 seeds)                    0.041-0.044   0.040 / 0.044

  So no sensor or sampling change tried closes it with the preset's filter, and the smallest
  change found that does is: a gauge at the quarter point (node 1) beside each midspan gauge,
  500 Hz sampling, and the filter's torque-disturbance intensity matched to the simulated plant
  (0). Over ten seeds the midspan rate of the rocker still exceeds 10 % once (0.103). Why each
  part is needed:

  1. *Filter tuning.* The design's process noise includes a white torque disturbance
     (``torque_noise = 1e-6``) that the simulated plant does not have. It dominates the design's
     Riccati solution (rate-error RMS 0.31 1/(m s) at 1e-6, 0.079 at 1e-8; four decades of
     ``elastic_noise``, 1e-6 to 1e-2, change it by 1 %), so the filter lets the rates jump at
     every sample and follows the gauge noise: error 0.13 1/(m s) against a signal of 0.19, which
     is itself mostly vibration of modes 3-4 that this noisy estimate excites through the
     feedback (57 % of the rate power; 2-4 % with the matched filter). With
     ``torque_noise = 0`` (1e-10 and 1e-12 give the same) the nonlinear predictor -- the
     plant's own equations under the known torque -- carries the estimate and the gauges only
     correct it; the speed tracking is unchanged (0.172 rad/s RMS at 200 Hz either way). A real
     rig has torque disturbances (friction, motor ripple), so the default stays as a robustness
     allowance: the 10 % holds only for a filter matched to the plant it runs on.
  2. *Gauge positions.* Midspan gauges sit on the curvature node of the antisymmetric modes 3-4
     (second bending of coupler and rocker, 54.6-62.9 Hz; ``sin(2 pi x / L) = 0`` at ``L/2``):
     per unit peak curvature they read 0.010-0.130 of those modes against >= 1.0 of the others.
     A quarter-point gauge beside each (``sin(2 pi / 4) = 1``) makes every mode read >= 1.0.
  3. *Sampling.* At 200 Hz modes 5-6 (third bending, 129.0-143.4 Hz) fold to ``200 - f`` =
     56.6-71.0 Hz, onto modes 3-4 (closest approach 0.48 Hz over the turn), where the sampled
     filter cannot tell them apart; above 287 Hz nothing folds.

  Checks: the simulated error of the closing change is 0.79 of what the design's Riccati
  solution predicts (5.5e-3 vs 6.9e-3 1/(m s); seeds 0-2: 0.78-1.00), so the filter does what
  it was designed to do; with the preset's filter the design predicts 0.31 against 0.13
  simulated (it assumes the absent disturbance). What remains is in modes 5-6, whose
  curvature (~1e-5 1/m) is far below the 2e-4 1/m gauge noise: < 1 % of the rate signal,
  about three quarters of the remaining error. Part of the matched filter's error at 200 Hz is
  the predictor's own: four times as many RK4 substeps (``h w_max = 0.125`` instead of 0.5; an
  experiment outside the package) bring the matched midspan 200 Hz case from 0.150 to 0.100
  (the phase error of the 142 Hz mode), at 500 Hz 0.083 to 0.080. The curvatures themselves are
  estimated to 0.058 with the preset's settings and 0.006 with the closing change.

Robustness to parameter errors (5-node plant without chord shortening unless stated, mass per
length and EI each off by 10 %, the frequencies moving as ``sqrt(EI / m)``; frozen-angle loops
of :mod:`flexmech.control.noc_robustness` at the 36 scheduling angles, largest spectral radius;
10 s runs at 2.4166 rad/s, speed error RMS / max after 1 s [rad/s])::

    plant (m, EI)        actuator input:  radius  10 s run      rigid-body input:  radius  10 s run
    design model                          0.9967  0.167/0.86                       0.9970  0.167/0.86
    (+10 %, +10 %)                        0.9968  0.125/0.66                       0.9970  0.123/0.64
    (+10 %, -10 %)                        1.0375  lost tracking                    0.9981  0.124/0.64
    (-10 %, +10 %)                        1.0527  torque saturated                 0.9985  0.215/1.11
    (-10 %, -10 %)                        0.9967  0.211/1.07                       0.9970  0.215/1.11
    17-node truth plant                   1.0104  0.183/1.02                       0.9970  0.167/0.87
    17-node truth, (+10 %, -10 %)         1.0997  lost tracking                    0.9981  0.125/0.64

The same-sign errors change the rigid inertia by 10 % but not the frequencies, and the earlier
design held them: the cause was the frequency error, not the speed loop. Its unstable poles (m
+10 %, EI -10 %, crank at 5.24 rad) sit at 12.8 Hz (plant modes 1-2 at 13.2-15.9 Hz), 49.7 Hz
(mode 3) and 89 Hz (a mix of the rigid body, mode 2 and mode 5, which folds to 80 Hz). Keeping
the actuator input only on the rigid body and modes 1-2 is not enough (17-node truth plant with
m +10 %, EI -10 %: 1.045). Over EI errors alone (mass exact) the actuator-input design is
unstable from -2 % and from +5 %; the rigid-body input holds -20 % to +30 % (1.0016 at -30 %).
Larger elastic process noise (1e-2 to 1e2) did not help (1.03-1.10); a smaller torque noise with
the actuator input holds the 5-node plants from 1e-8 down (a disturbance of 1 mN m rms, a tenth
of the allowance) but not the 17-node truth plant with m +10 %, EI -10 % (1.009 at 1e-8).
Projecting the LQ gain off modes 5-6 (above Nyquist) stabilizes the state feedback alone but not
the loop (1.03-1.06): the estimator is what must change. The midspan curvatures stay at the
rigid motion's quasi-static level (0.0057-0.0089 1/m on these plants, 0.0104 / 0.0084 on the
17-node truth plant with m +10 %, EI -10 %); on the nominal plants nothing is lost: design model
0.167/0.863 rad/s, 0.0069/0.0065 1/m with either input, 17-node truth plant 0.167/0.865 against
0.183/1.017 with the actuator input (curvatures 0.0065/0.0067 against 0.0067/0.0071). Frozen
analysis is a guide: it gives the earlier design 1.010 on the nominal 17-node truth plant, which
the simulation holds.

Weights follow Bryson's rule (``Q_ii = 1 / x_i,max^2``, ``R = 1 / tau_max^2``); noise
intensities follow the sensors (encoder quantization ``(2 pi / counts)^2 / 12``, gauge noise
variance, each times ``T`` so that ``R_q = V / T`` is the per-sample variance). Defaults are in
:class:`NocLqgOptions`.

Symbol table
------------
| Quantity                              | Symbol      | Code name            | Unit        |
|---------------------------------------|-------------|----------------------|-------------|
| independent state [phi, v]            | x           | ``x``                | rad, 1/m, . |
| reference state                       | x_r         | ``x_ref``            | same        |
| LQ gain (Euler form, eq. 6.44)        | L = p_Z k   | ``K``                | N m / unit  |
| Kalman gain (Euler form, eq. 6.16)    | H_e         | ``H``                | 1/s / unit  |
| Euler-form plant (eqs. 6.11-6.12)     | A_e, B_e    | ``A_e``, ``B_e``     | 1/s, .      |
| NOC (eq. 3.75)                        | N           | ``N``                | -           |
| crank torque                          | tau         | ``u``                | N m         |
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flexmech.control.digital import (
    SamplingWarning,
    check_sampling,
    digital_kalman,
    digital_lqr,
    resonances,
)
from flexmech.control.sampling import zoh
from flexmech.errors import ConfigError, DesignError, field_error
from flexmech.integrators.etdrk4 import etdrk4_operators, etdrk4_step
from flexmech.integrators.rk4 import rk4
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.kinematics import configuration
from flexmech.mechanisms.fourbar.noc import noc

#: Crank reference ``t -> (theta2 [rad], theta2_dot [rad/s], theta2_ddot [rad/s^2])``.
CrankReference = Callable[[float], tuple[float, float, float]]

ESTIMATORS = ("nonlinear", "linear")
#: Where the Kalman design's torque disturbance enters (:class:`NocLqgOptions`): on the
#: rigid-body mode only, or through the actuator's column ``M''^-1 p`` (every mode).
TORQUE_NOISE_INPUTS = ("rigid-body", "actuator")
#: How the nonlinear estimator integrates the coupled equations over a sample: classical RK4
#: with ``h w_max <= 0.5`` substeps, or one ETDRK4 step (exponential: the design model's linear
#: elastic part exactly, :func:`flexmech.integrators.etdrk4.etdrk4_operators`).
PREDICTORS = ("rk4", "etdrk4")
#: The elastic part of the reference state ``x_r``: ``"zero"``, undeformed links (the thesis,
#: Sec. 6.1), or ``"quasi-static"``, the deflection the reference motion's inertial loads
#: impose (:meth:`NocLqgController.reference_deflection`).
REFERENCE_DEFLECTIONS = ("zero", "quasi-static")


@dataclass(frozen=True)
class NocLqgOptions:
    """Design options of the NOC-LQG controller, with the defaults and their reasons.

    Bryson's rule: each ``max_*`` is the largest deviation one accepts before paying as much as
    for ``max_torque`` of torque. The defaults are sized on the Table 7.1 linkage at the
    thesis' 2.4166 rad/s, where the rigid inverse-dynamics torque peaks at 1.3 N m and the
    quasi-static midspan curvatures of coupler and rocker reach about 0.017 1/m:

    Parameters
    ----------
    max_angle_error : float
        [rad]; 0.005 rad (0.3 deg), a tracking tolerance for a crank turning steadily.
    max_speed_error : float
        [rad/s]; 0.02 rad/s, under 1 % of the set speed. With 0.02 rad and 0.1 rad/s the loop
        let the crank speed sag by 0.5 rad/s RMS through the high-inertia part of the turn
        (3-node links, 200 Hz); the tighter values bring it to ~0.1 rad/s at the same
        curvature level.
    max_curvature : float
        [1/m]; 0.002 1/m, about a tenth of the quasi-static midspan curvature: vibration is
        penalized well above tracking, as the thesis' aim of rigid-like motion requires.
    max_curvature_rate : float
        [1/(m s)]; 0.2 1/(m s), i.e. ``max_curvature`` times the first resonance (~90 rad/s).
    max_torque : float
        [N m]; 1 N m, the size of the feedforward torque.
    torque_noise : float
        Intensity of the torque disturbance [N^2 m^2 s]: 1e-6, a white torque of 10 mN m rms
        over a 50 Hz band (1 % of the feedforward). Larger values make the filter follow the
        gauge noise (rate estimates noisier than the suppressed vibration itself). This
        setting decides the curvature-rate estimate: it dominates the filter's Riccati solution,
        and 0 (a filter matched to a simulated plant without disturbance) is part of the change
        that meets issue 5's 10 % (module notes); 1e-6 stays the default as the allowance a real
        rig (friction, motor ripple) needs. These measurements are of the torque entering
        through the actuator (``torque_noise_input = "actuator"``); on the rigid-body mode
        (default) 1e-4 changes the 10 s speed error RMS by less than 0.03 rad/s and the frozen
        loops on the +-10 % plants stay stable (<= 0.9996).
    elastic_noise : float
        Intensity of the process noise on each curvature acceleration [1/(m^2 s^3)], the
        model error of the linear model: 1e-4 (the estimate barely depends on it once the
        nonlinear predictor removes the model error).
    torque_noise_input : {"rigid-body", "actuator"}
        Where the torque disturbance enters the Kalman design (:func:`process_noise_input`):
        ``"rigid-body"`` (default), on the rigid-body mode only (``e_0 / M''_00``); ``"actuator"``,
        through the motor's column ``M''^-1 p`` into every elastic mode (the thesis). The
        actuator input makes the filter fit the design model's frequencies: on the 5-node plant
        with mass and EI 10 % off in opposite directions the loop loses tracking (frozen
        spectral radius 1.038 and 1.053), the rigid-body input holds all four sign combinations
        (<= 0.9985; speed error RMS 0.12-0.22 rad/s, midspan curvature <= 0.0089 1/m over 10 s)
        at no cost on the nominal plants (module notes).
    schedule_points : int
        Crank angles of the gain schedule (>= 1): 36, every 10 degrees.
    estimator : {"nonlinear", "linear"}
        How the Kalman predictor propagates the estimate between samples (module notes):
        ``"nonlinear"`` (default) with the coupled equations themselves and the scheduled
        Euler-form gain, ``"linear"`` with the linearized deviation model (the thesis).
    predictor : {"rk4", "etdrk4"}
        The nonlinear estimator's integrator over a sample (:data:`PREDICTORS`): ``"rk4"``
        (default), classical RK4 in ``ceil(w_max T / 0.5)`` substeps (10 at 200 Hz on 5-node
        links: 40 evaluations of the coupled equations); ``"etdrk4"``, one exponential step
        (4 evaluations) with the splitting ``A`` of the design model at the scheduling angle
        nearest the reference, whose operators are computed once at design time. Measured
        (5-node preset, 200 Hz, seeds 0-2): the step takes 12 us instead of 87 us in the
        compiled loop (B4), the one-sample curvature increment errs by a median 2.7e-4 against
        RK4's 4.4e-4 (max 3.1e-3 against 7.9e-4), and issue 5's curvature-rate estimate is a
        little worse: 0.151-0.177 against 0.111-0.150 with the matched filter and midspan
        gauges (0.130-0.138 against 0.093-0.128 with 144 scheduling angles), equal with
        quarter-point gauges (0.102-0.114 against 0.099-0.118) and with the preset's filter.
    reference_deflection : {"zero", "quasi-static"}
        The elastic part of the reference state ``x_r`` (:data:`REFERENCE_DEFLECTIONS`):
        ``"zero"`` (default; the thesis, Sec. 6.1: undeformed links) or ``"quasi-static"``, the
        design model's deflection in equilibrium with the reference motion
        (:meth:`NocLqgController.reference_deflection`; the reference must have a ``speed``,
        as :class:`~flexmech.simulation.trajectories.CrankSpeedReference` has). The zero
        reference makes the curvature gains fight the bending the motion imposes. Measured at
        2.4166 rad/s on the preset's truth plant, 6 s, RMS after 1 s (module notes): speed error
        0.031 against 0.200 rad/s (PID 0.039), midspan vibration 0.00077 / 0.00097 against
        0.00353 / 0.00476 1/m (PID 0.00418 / 0.00534). The preset therefore sets
        ``"quasi-static"``; the default here stays the thesis' so that designs on references
        without a set speed, and the numbers measured before the option, are unchanged.
    """

    max_angle_error: float = 0.005
    max_speed_error: float = 0.02
    max_curvature: float = 0.002
    max_curvature_rate: float = 0.2
    max_torque: float = 1.0
    torque_noise: float = 1e-6
    elastic_noise: float = 1e-4
    schedule_points: int = 36
    estimator: str = "nonlinear"
    predictor: str = "rk4"
    torque_noise_input: str = "rigid-body"
    reference_deflection: str = "zero"

    def __post_init__(self) -> None:
        problems = []
        for name in ("max_angle_error", "max_speed_error", "max_curvature",
                     "max_curvature_rate", "max_torque"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                problems.append(field_error(f"controller.{name}", "must be a positive number",
                                            value))
        for name in ("torque_noise", "elastic_noise"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                problems.append(field_error(f"controller.{name}",
                                            "must be a non-negative number", value))
        if not (isinstance(self.schedule_points, int) and self.schedule_points >= 1):
            problems.append(field_error("controller.schedule_points",
                                        "must be an integer >= 1", self.schedule_points))
        else:
            from flexmech.limits import MAX_TABLE_POINTS, count_problem

            problems += count_problem("controller.schedule_points", self.schedule_points,
                                      self.schedule_points, MAX_TABLE_POINTS,
                                      "design angles (one Riccati solve each)",
                                      "36 (every 10 degrees) is the default")
        if self.estimator not in ESTIMATORS:
            problems.append(field_error("controller.estimator",
                                        f"must be one of {ESTIMATORS}", self.estimator))
        if self.predictor not in PREDICTORS:
            problems.append(field_error("controller.predictor",
                                        f"must be one of {PREDICTORS}", self.predictor))
        if self.torque_noise_input not in TORQUE_NOISE_INPUTS:
            problems.append(field_error("controller.torque_noise_input",
                                        f"must be one of {TORQUE_NOISE_INPUTS}",
                                        self.torque_noise_input))
        if self.reference_deflection not in REFERENCE_DEFLECTIONS:
            problems.append(field_error("controller.reference_deflection",
                                        f"must be one of {REFERENCE_DEFLECTIONS}",
                                        self.reference_deflection))
        if problems:
            raise ConfigError(problems)

    @property
    def etdrk4_predictor(self) -> bool:
        """The prediction is one ETDRK4 step (it needs design-time operators)."""
        return self.estimator == "nonlinear" and self.predictor == "etdrk4"


@dataclass(frozen=True)
class NocLqgController:
    """The scheduled NOC-LQG controller; use :func:`design_noc_lqg` to build it.

    Follows the controller protocol of :func:`flexmech.simulation.sampled_data.simulate_sampled`:
    ``reset(x0) -> xhat`` and ``step(t, y, xhat) -> (u, xhat_next, xhat)``.

    Attributes
    ----------
    model : FourBarModel
    reference : CrankReference
    sample_time : float [s]
    angles : (S,) array
        Scheduling crank angles [rad] in ``[0, 2 pi)``.
    A_e, E_e : (S, n, n) arrays
        Euler-form state matrix and ZOH averaging matrix at each angle.
    B : (S, n) array
        Continuous input column ``[0; M''^-1 p]``.
    K : (S, n) array
        LQ gains (eq. 6.44), torque [N m] per unit deviation.
    H : (S, n, p) array
        Euler-form Kalman gains ``H_e`` (eq. 6.16).
    C : (p, n) array
        Output matrix of the measured channels.
    input_limit : float
        Actuator limit [N m] used to clip the torque fed to the estimator.
    initial_estimate : (n,) array or None
        ``xhat_0``; ``None``: at rest, undeformed, at the reference's initial angle.
    predictor_substeps : int
        RK4 substeps of the nonlinear predictor (``options.predictor = "rk4"``).
    predictor_operators : (S, 7, n, n) array or None
        ETDRK4 operators of ``A`` at each scheduling angle for the step ``sample_time``
        (``options.predictor = "etdrk4"``; :func:`flexmech.integrators.etdrk4.etdrk4_operators`).
    deflection_speed : float
        [rad/s] the crank speed of ``deflection_table``: the reference's set speed
        (``reference.speed``) unless given.
    deflection_table : (P, n_e) array or None
        ``options.reference_deflection = "quasi-static"``: the design model's quasi-static
        deflection :meth:`FourBarModel.quasi_static_deflection` at ``deflection_speed`` at the
        ``P`` equally spaced crank angles ``2 pi j / P`` (:func:`table_points`: the scheduling
        angles and as many between them as make ``P >= 72``), computed here when not given.
        ``None`` otherwise.
    """

    model: FourBarModel
    reference: CrankReference
    sample_time: float
    angles: np.ndarray
    A_e: np.ndarray
    E_e: np.ndarray
    B: np.ndarray
    K: np.ndarray
    H: np.ndarray
    C: np.ndarray
    options: NocLqgOptions = field(default_factory=NocLqgOptions)
    input_limit: float = math.inf
    initial_estimate: np.ndarray | None = None
    open_loop_resonances: np.ndarray = field(default_factory=lambda: np.zeros(0))
    predictor_substeps: int = 1
    predictor_operators: np.ndarray | None = None
    deflection_speed: float = math.nan
    deflection_table: np.ndarray | None = None
    #: Trigonometric-interpolation coefficients of ``deflection_table`` (``rfft / P``).
    deflection_coefficients: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self._tabulate_deflection()
        # The compiled step selects the predictor by whether the operators exist; the options
        # must say the same (a controller whose options were replaced after the design does not).
        wants = self.options.etdrk4_predictor
        shape = (self.angles.size, 7, 2 * self.model.num_dof, 2 * self.model.num_dof)
        if wants != (self.predictor_operators is not None) or (
                wants and np.shape(self.predictor_operators) != shape):
            raise ConfigError(field_error(
                "predictor_operators", f"must be {shape} exactly when options.estimator is "
                "'nonlinear' and options.predictor 'etdrk4'",
                None if self.predictor_operators is None else np.shape(self.predictor_operators),
                "design the controller with design_noc_lqg and these options"))

    def _tabulate_deflection(self) -> None:
        """Fill ``deflection_table`` (and its Fourier coefficients) for the quasi-static
        reference; refuse a table given for the other option."""
        if self.options.reference_deflection != "quasi-static":
            if self.deflection_table is not None:
                raise ConfigError(field_error(
                    "deflection_table", "must be None unless options.reference_deflection "
                    "is 'quasi-static'", np.shape(self.deflection_table)))
            return
        speed = self.deflection_speed
        if not math.isfinite(speed):
            speed = float(getattr(self.reference, "speed", math.nan))
        if not (math.isfinite(speed) and speed != 0.0):
            raise ConfigError(field_error(
                "deflection_speed", "must be a finite non-zero crank speed [rad/s] for "
                "options.reference_deflection = 'quasi-static'", speed,
                "give it, or a reference with a `speed` attribute (CrankSpeedReference)"))
        table = self.deflection_table
        if table is None:
            points = table_points(self.angles.size)
            grid = np.arange(points) * 2 * math.pi / points
            table = np.array([self.model.quasi_static_deflection(float(a), speed)
                              for a in grid])
        table = np.asarray(table, dtype=float)
        if table.ndim != 2 or table.shape[1] != self.model.num_elastic or table.shape[0] < 2:
            raise ConfigError(field_error(
                "deflection_table", f"must be (P >= 2, {self.model.num_elastic})",
                np.shape(table)))
        object.__setattr__(self, "deflection_speed", float(speed))
        object.__setattr__(self, "deflection_table", table)
        object.__setattr__(self, "deflection_coefficients",
                           np.fft.rfft(table, axis=0) / table.shape[0])

    # ------------------------------------------------------------------ helpers
    @property
    def num_states(self) -> int:
        return 2 * self.model.num_dof

    def reference_deflection(self, angle: np.ndarray, rate: np.ndarray, acc: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """``(q_r, q_r_dot)``, each (m, n_e): the elastic part of the reference state at the
        reference motions ``(angle [rad], rate [rad/s], acc [rad/s^2])``, each (m,).

        ``"zero"``: zeros (the thesis). ``"quasi-static"``: ``q_r = (rate / W)^2 g(angle)`` with
        ``g`` the trigonometric interpolant of ``deflection_table`` (exact at its angles, every
        derivative continuous) and ``W = deflection_speed``; ``q_r_dot`` its time derivative
        ``(rate / W)^2 g'(angle) rate + 2 rate acc / W^2 g(angle)`` (``dq_s/dtheta theta_dot``
        at constant speed). The ``(rate / W)^2`` scaling: at constant speed the inertial loads
        are quadratic in the speed and the deflection is linear in them (small deflections);
        against :meth:`FourBarModel.quasi_static_deflection` at 1.45 and 3.38 rad/s of a table
        at 2.4166 rad/s (Table 7.1 links, 5 nodes, 36 angles) it errs by 0.041 % / 0.061 % (Frobenius,
        relative), 0.09 % / 0.14 % at the worst angle. During a speed change it is the
        constant-speed deflection at the reference's own speed: the load of the crank's
        angular acceleration is left out (none after the step of the ``"step"`` profile)."""
        angle = np.atleast_1d(np.asarray(angle, dtype=float))
        ne = self.model.num_elastic
        c = self.deflection_coefficients
        if c is None:
            return np.zeros((angle.size, ne)), np.zeros((angle.size, ne))
        rate = np.atleast_1d(np.asarray(rate, dtype=float))
        acc = np.atleast_1d(np.asarray(acc, dtype=float))
        P = self.deflection_table.shape[0]
        k = np.arange(c.shape[0])
        weight = np.where((k == 0) | (2 * k == P), 1.0, 2.0)   # the real form of the series
        phase = np.exp(1j * np.multiply.outer(angle, k)) * weight
        g = np.real(phase @ c)
        g_prime = np.real((phase * (1j * k)) @ c)
        W = self.deflection_speed
        scale = (rate / W) ** 2
        q = scale[:, None] * g
        qdot = (scale * rate)[:, None] * g_prime + (2 * rate * acc / W**2)[:, None] * g
        return q, qdot

    def reference_state(self, t: float) -> tuple[np.ndarray, float]:
        """``(x_r, theta2_r_ddot)`` at ``t``: the crank reference and the elastic reference
        of ``options.reference_deflection`` (:meth:`reference_deflection`)."""
        angle, rate, acc = self.reference(t)
        r = self.model.num_dof
        x = np.zeros(self.num_states)
        x[0], x[r] = angle, rate
        q, qdot = self.reference_deflection(angle, rate, acc)
        x[1:r], x[r + 1:] = q[0], qdot[0]
        return x, float(acc)

    def schedule(self, angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                              np.ndarray, np.ndarray]:
        """``(A_e, E_e, B, K, H)`` interpolated linearly (periodically) at a crank angle."""
        i, j, a = self._schedule_position(angle)
        b = 1.0 - a
        return (b * self.A_e[i] + a * self.A_e[j], b * self.E_e[i] + a * self.E_e[j],
                b * self.B[i] + a * self.B[j], b * self.K[i] + a * self.K[j],
                b * self.H[i] + a * self.H[j])

    def reference_terms(self, x_ref: np.ndarray, acc: float,
                        next_state: np.ndarray | None = None
                        ) -> tuple[np.ndarray, float, np.ndarray]:
        """Decoupled forces of the reference motion and what they imply.

        ``next_state``: ``x_r`` one sample later, needed by the quasi-static reference
        (``options.reference_deflection``) for the elastic reference accelerations.

        Returns
        -------
        w_ref : (N,) array
            ``M(Z_r) Z_r_ddot + h(Z_r, Z_r_dot)`` (eq. 4.46 with rigid links, ``f = 0``) of
            the crank motion of ``x_ref`` with undeformed links, whatever its elastic part:
            the feedforward stays the rigid motion's.
        torque_ref : float
            ``p^T N_r^T w_ref`` [N m]: the rigid inverse-dynamics torque.
        drift : (n,) array
            ``c = f(x_r, tau_r) - x_r_dot``: the accelerations the reference's inertial loads
            give the flexible mechanism (at ``x_ref``) beyond the reference's own. For the
            quasi-static reference the elastic ``q_r_ddot`` is the difference
            ``(q_r_dot(t + T) - q_r_dot(t)) / T``, what the Euler-form predictor needs.
        """
        r = self.model.num_dof
        deformed = self.deflection_coefficients is not None     # the quasi-static reference
        if deformed and next_state is None:
            raise ValueError("reference_terms of the quasi-static reference needs next_state")
        rigid = np.zeros(self.num_states)
        rigid[0], rigid[r] = x_ref[0], x_ref[r]
        phi, v = rigid[:r], rigid[r:]
        terms = self.model.coupled(phi, v)
        vdot = np.zeros(r)
        vdot[0] = acc
        Zdd = terms.N @ vdot + terms.Ndot @ v
        M, h, f = self.model.decoupled(terms.config.Z, terms.N @ v)
        w_ref = M @ Zdd + h + f
        torque_ref = float(terms.N[:, 0] @ w_ref)
        drift = np.zeros(self.num_states)
        if deformed:
            accel = self.model.accelerations(x_ref[:r], x_ref[r:], torque_ref)
            vdot[1:] = (next_state[r + 1:] - x_ref[r + 1:]) / self.sample_time
        else:
            rhs = terms.rhs.copy()
            rhs[0] += torque_ref
            accel = np.linalg.solve(terms.mass, rhs)
        drift[r:] = accel - vdot
        return w_ref, torque_ref, drift

    def nearest_schedule_index(self, angle: float) -> int:
        """The scheduling angle nearest ``angle`` (periodically)."""
        i, j, a = self._schedule_position(angle)
        return i if a < 0.5 else j

    def _schedule_position(self, angle: float) -> tuple[int, int, float]:
        """``(i, j, a)``: ``angle`` lies the fraction ``a`` of the way from scheduling angle
        ``i`` to the next, ``j`` (periodically); ``(0, 0, 0.0)`` for a single angle. The
        compiled step (``compiled_noc_lqg.noc_lqg_step``) computes the same three numbers."""
        S = self.angles.size
        if S == 1:
            return 0, 0, 0.0
        position = (angle % (2 * math.pi)) / (2 * math.pi) * S
        i = int(position) % S
        return i, (i + 1) % S, position - int(position)

    def _propagate(self, t: float, x: np.ndarray, torque: float, nearest: int) -> np.ndarray:
        """``x(t + T)`` of the coupled equations under the held torque.

        ``options.predictor = "rk4"``: classical RK4 with ``predictor_substeps`` steps (each
        step ``h`` has ``h w_max <= 0.5`` for the highest resonance of the design model: RK4's
        ``|R(i y)| ~ 1 - y^6 / 144``, an amplitude error of ~1e-4 and a phase error of
        ~2.4e-4 rad per step at ``y = 0.5``). ``"etdrk4"``: one ETDRK4 step with the design
        model's ``A`` at the scheduling angle ``nearest`` (the one nearest the reference)."""
        f = self.model.torque_dynamics
        if self.predictor_operators is not None:
            return etdrk4_step(lambda z: f(t, z, torque), x, self.predictor_operators[nearest])
        steps = self.predictor_substeps
        return rk4(lambda s, z: f(s, z, torque), t, x, self.sample_time / steps, steps)

    # ------------------------------------------------------------------ protocol
    def reset(self, x0: np.ndarray) -> np.ndarray:
        if self.initial_estimate is not None:
            return np.asarray(self.initial_estimate, dtype=float).copy()
        xhat = np.zeros(self.num_states)
        xhat[0] = self.reference(0.0)[0]
        return xhat

    def step(self, t: float, y: np.ndarray, xhat: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One sample of Fig. 6.1: control from ``xhat_k`` (a-priori), then the prediction."""
        r = self.model.num_dof
        T = self.sample_time
        x_ref, acc = self.reference_state(t)
        x_ref_next, _ = self.reference_state(t + T)
        A_e, E_e, B, K, H = self.schedule(x_ref[0])
        w_ref, torque_ref, drift = self.reference_terms(x_ref, acc, x_ref_next)
        # NOC filter at the estimated configuration (eq. 6.3): the crank column of N(xhat).
        try:
            N = noc(self.model.fourbar, configuration(self.model.fourbar, xhat[:r]))
            feedforward = float(N[:, 0] @ w_ref)
        except ValueError:   # the estimate left the closable range: fall back to N_r
            feedforward = torque_ref
        e = xhat - x_ref
        u = feedforward - float(K @ e)                                    # eq. 6.22
        applied = min(max(u, -self.input_limit), self.input_limit)
        innovation = np.asarray(y, dtype=float) - self.C @ xhat
        if self.options.estimator == "nonlinear":
            try:
                predicted = self._propagate(t, xhat, applied,
                                            self.nearest_schedule_index(x_ref[0]))
            except ValueError:   # estimate outside the closable range: linear prediction
                predicted = None
            if predicted is not None:
                return np.array([u]), predicted + T * (H @ innovation), xhat
        e_next = e + T * (A_e @ e + E_e @ (B * (applied - torque_ref) + drift)
                          + H @ innovation)                               # eq. 6.10
        return np.array([u]), x_ref_next + e_next, xhat


def table_points(schedule_points: int) -> int:
    """Crank angles of the quasi-static reference table: the smallest multiple of
    ``schedule_points`` that is >= 72 (every 5 degrees or finer), so the scheduling angles are
    among them. The trigonometric interpolant of ``q_s`` (Table 7.1 links, 2.4166 rad/s, 3 and
    5 nodes alike, against 360 solves over the turn) errs by 40 % of the largest deflection from
    12 samples, 0.18 % from 36 and < 0.005 % from 72: ``q_s`` changes quickly near the
    high-inertia configuration, and coarser tables alias it."""
    return schedule_points * math.ceil(72 / schedule_points)


def linear_model(model: FourBarModel, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the design model at crank angle ``angle`` [rad] (eq. 6.1, module notes).

    ``A = [[0, I], [-M''^-1 K'', -M''^-1 D'']]`` and ``B = [0; M''^-1 p]`` with ``M''`` at the
    undeformed configuration: the decoupled equations linearized about rest (Coriolis terms
    vanish, eq. 4.44) and projected by the NOC.
    """
    r = model.num_dof
    phi = np.zeros(r)
    phi[0] = angle
    v = np.zeros(r)
    A = model.linearized_jacobian(phi, v, prescribed=False)
    mass = model.coupled(phi, v).mass
    B = np.zeros(2 * r)
    B[r:] = np.linalg.solve(mass, np.eye(r)[0])
    return A, B


def process_noise_input(model: FourBarModel, angle: float, options: NocLqgOptions
                        ) -> np.ndarray:
    """``G`` (2 r, 1 + n_e): how the Kalman design's process noises enter ``x = [phi, v]``.

    Column 0 is the torque disturbance (intensity ``options.torque_noise``), the others the
    noise on each curvature acceleration (``options.elastic_noise``). With
    ``torque_noise_input = "actuator"`` the torque enters like the motor's, through
    ``B = [0; M''^-1 p]``, and so drives every elastic mode as hard as white noise up to the
    Nyquist frequency would. With ``"rigid-body"`` it is projected on the rigid-body mode of
    ``M'' v_dot + K'' phi = p tau``: ``K'' = diag(0, Omega)`` has the null vector ``e_0`` (the
    crank angle with undeformed links), so the mode's acceleration under a torque ``d`` is
    ``e_0 d / M''_00`` -- a slow disturbance (friction, ripple, a feedforward that misjudges the
    inertia) accelerates the linkage as a rigid body and bends it only quasi-statically.
    """
    r = model.num_dof
    ne = model.num_elastic
    G = np.zeros((2 * r, 1 + ne))
    if options.torque_noise_input == "actuator":
        G[:, 0] = linear_model(model, angle)[1]
    else:
        phi = np.zeros(r)
        phi[0] = angle
        G[r, 0] = 1.0 / model.coupled(phi, np.zeros(r)).mass[0, 0]
    G[r + 1:, 1:] = np.eye(ne)
    return G


def bryson_weights(model: FourBarModel, options: NocLqgOptions) -> tuple[np.ndarray, float]:
    """``(Q, R)`` by Bryson's rule on ``[theta2, q, theta2_dot, q_dot]`` and the torque."""
    ne = model.num_elastic
    diagonal = np.concatenate([[options.max_angle_error], np.full(ne, options.max_curvature),
                               [options.max_speed_error],
                               np.full(ne, options.max_curvature_rate)])
    return np.diag(1.0 / diagonal**2), 1.0 / options.max_torque**2


def design_noc_lqg(model: FourBarModel, reference: CrankReference, C: np.ndarray,
                   measurement_std: np.ndarray, *, sample_time: float,
                   options: NocLqgOptions | None = None, input_limit: float = math.inf,
                   initial_estimate: np.ndarray | None = None) -> NocLqgController:
    """Design the scheduled Euler-form NOC-LQG (Secs. 6.2-6.3) for the four-bar.

    Parameters
    ----------
    model : FourBarModel
    reference : callable
        Crank reference ``t -> (angle, rate, acceleration)``.
    C : (p, 2 r) array
        Output matrix of the channels the Kalman filter reads (e.g. the crank angle and two
        midspan curvatures).
    measurement_std : (p,) array
        Per-sample noise standard deviation of each channel (unit of the channel); the
        Euler-form intensity is ``V = diag(std^2) T`` (``R_q = V / T``, eq. 6.15).
    sample_time : float
        [s].
    options : NocLqgOptions
    input_limit : float
        Torque limit [N m] of the actuator (clips the torque the estimator propagates).

    Raises
    ------
    DesignError
        When sampling at ``sample_time`` makes the design model not stabilizable or not
        detectable at some scheduling angle (the message names the angle and the resonance),
        or a Riccati equation cannot be solved.

    Warns
    -----
    SamplingWarning
        Once, if ``sample_time`` is slower than twice a resonance of the design model.
    """
    options = options or NocLqgOptions()
    r = model.num_dof
    n = 2 * r
    C = np.atleast_2d(np.asarray(C, dtype=float))
    if C.shape[1] != n:
        raise ConfigError(field_error("C", f"must have {n} columns (the state [phi, v])",
                                      C.shape))
    std = np.asarray(measurement_std, dtype=float).ravel()
    if std.size != C.shape[0] or np.any(~np.isfinite(std)) or np.any(std <= 0):
        raise ConfigError(field_error(
            "measurement_std", f"must hold {C.shape[0]} positive numbers, one per channel",
            std.tolist(), "give a quantized encoder its resolution / sqrt(12)"))
    Q, R = bryson_weights(model, options)
    V = np.diag(std**2) * sample_time
    ne = model.num_elastic
    W = np.diag(np.concatenate([[options.torque_noise], np.full(ne, options.elastic_noise)]))
    initial_angle = float(reference(0.0)[0])
    S = options.schedule_points
    angles = (np.arange(S) * 2 * math.pi / S) if S > 1 else np.array([initial_angle])
    A_e = np.zeros((S, n, n))
    E_e = np.zeros((S, n, n))
    Bs = np.zeros((S, n))
    Ks = np.zeros((S, n))
    Hs = np.zeros((S, n, C.shape[0]))
    slow = []
    found = np.zeros(0)
    operators = np.zeros((S, 7, n, n)) if options.etdrk4_predictor else None
    for s, angle in enumerate(angles):
        A, B = linear_model(model, float(angle))
        G = process_noise_input(model, float(angle), options)
        where = f"at the scheduling crank angle {angle:.4g} rad"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", SamplingWarning)
            try:
                check_sampling(A, B[:, None], sample_time)
                check_sampling(A.T, C.T, sample_time, purpose="estimation")
            except DesignError as exc:
                raise DesignError(f"{where}: {exc}") from None
        slow += [w for w in caught if issubclass(w.category, SamplingWarning)]
        found = np.union1d(found, np.round(resonances(A), 6))
        try:
            # The Euler-form gains from SciPy's shift-form DARE (~100 times faster here than the
            # Euler Riccati iteration, which digital_lqr / digital_kalman fall back to themselves
            # when the DARE fails): k_e = k_q and H_e = H_q / T (eqs. 6.16, 6.44; checked in
            # tests/control/test_noc_lqg.py).
            K = digital_lqr(A, B[:, None], Q, R, sample_time, operator="shift", check=False).K[0]
            H = digital_kalman(A, C, W, V, sample_time, G=G, operator="shift",
                               check=False).H / sample_time
        except DesignError as exc:
            raise DesignError(f"{where}: {exc}") from None
        plant = zoh(A, np.eye(n), sample_time)
        A_e[s], E_e[s] = plant.A_e, plant.B_e
        if operators is not None:
            # SciPy expm of the whole block matrix, not the mode-by-mode operator_table: this
            # A is the design model's exact linearization, with whatever damping it has (the
            # modal version assumes damping the modes diagonalize); once per design, ~5 ms.
            operators[s] = etdrk4_operators(A, sample_time)
        Bs[s], Ks[s], Hs[s] = B, K, H
    if slow:
        limit = math.pi / found.max()            # nyquist_sample_time over all the angles
        warnings.warn(f"NOC-LQG design: sampling interval T = {sample_time:g} s is slower than "
                      f"twice the highest resonance of the design model "
                      f"({found.max() / (2 * math.pi):.4g} Hz); use T < {limit:.4g} s "
                      "(Sec. 6.4.3)", SamplingWarning, stacklevel=2)
    w_max = float(found.max()) if found.size else 0.0
    substeps = max(1, math.ceil(w_max * sample_time / 0.5))
    return NocLqgController(model=model, reference=reference, sample_time=float(sample_time),
                            predictor_substeps=substeps, predictor_operators=operators,
                            angles=angles, A_e=A_e, E_e=E_e, B=Bs, K=Ks, H=Hs, C=C,
                            options=options, input_limit=float(input_limit),
                            initial_estimate=initial_estimate, open_loop_resonances=found)
