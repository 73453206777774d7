"""flexmech performance benchmarks (issue 6). Not part of the test suite.

Usage: ``python bench/run.py [--quick] [--json-only] [--skip B2 ...]``. Prints a human table,
then one JSON document (machine info, every case with absolute times and the ratio against the
baseline measured in the same run). Timings are medians of ``--repeats`` runs.

Cases (see bench/README.md for what each one is and what it is not):

* B1 / B2: the closed loop of issue 5, NOC-LQG on the Table 7.1 four-bar (5 nodes per flexible
  link), 200 Hz, encoder + two midspan gauges, step to 2.4166 rad/s, 10 s simulated (2 s with
  ``--quick``). B1: the whole loop compiled (``run_fourbar_loop(backend="compiled")``), with the
  default nonlinear predictor and with the thesis' linear one. B2: the same controller and plant
  the way a user would write them: the NumPy controller step and NumPy right-hand side with
  ``scipy.integrate.solve_ivp(method="BDF")`` once per sample (``backend="plain"``).
  Accuracy: max |midspan curvature - reference| over the run, the reference being the compiled
  loop at rtol 1e-10 (same controller, same noise).
* B1-plant: the plant alone under a held torque sequence (no controller), compiled DOPRI5 vs
  NumPy + BDF, for the integrator's share.
* B4: one NOC-LQG step: plain NumPy from Python; compiled kernel from Python; compiled kernel
  called in a compiled loop; both predictors.
* B5: RHS cost (plain and compiled) and B1-plant wall time against nodes per link, exponents.
* B6: the real ``flexmech simulate`` command in fresh processes with an empty Numba cache
  (compilation included) and warm (bench/startup.py).
* B3 (Exudyn) lives in bench/exudyn_fourbar.py; run it separately.
"""

# The timing lambdas below are called inside the loop iteration that defines them.
# ruff: noqa: B023

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time

import numpy as np
import scipy.integrate
from numba import njit

from flexmech.control.compiled_noc_lqg import noc_lqg_step, noc_lqg_step_kernel, reference_rows
from flexmech.integrators.dopri5 import dopri5
from flexmech.integrators.etdrk4 import etdrk4, table_index
from flexmech.integrators.etdrk4 import scratch as etd_scratch
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.compiled import compile_model, torque_rhs
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.mechanisms.fourbar.terms import fourbar_torque_rhs, operator_table
from flexmech.simulation.sampled_data import OPERATOR_POINTS

SAMPLE = 0.005


def model_with(nodes: int) -> FourBarModel:
    cfg = load_config(preset="cho1995-fourbar",
                      overrides=[f"coupler.nodes={nodes}", f"rocker.nodes={nodes}"])
    return FourBarModel(from_config(cfg))


def torque_at(k: int) -> float:
    """A held torque sequence exciting crank and links (a rigid-body spin-up plus a 7 Hz
    component): deterministic, the same for every method."""
    t = k * SAMPLE
    return 0.4 * (1.0 - math.exp(-t)) + 0.15 * math.sin(2 * math.pi * 7.0 * t)


def midspans(model: FourBarModel, states: np.ndarray) -> np.ndarray:
    r = model.num_dof
    out = []
    for curv in model.nodal_curvatures(states[:, :r]):
        out.append(curv[:, curv.shape[1] // 2])
    return np.stack(out, axis=1)


@njit(cache=True)
def _run_compiled(x, data, steps, rtol, atol, torques, states):
    work = np.zeros((8, x.size))
    stats = np.zeros(3, dtype=np.int64)
    h = 0.0
    states[0] = x
    for k in range(steps):
        status, h = dopri5(fourbar_torque_rhs, x, k * SAMPLE, (k + 1) * SAMPLE, torques[k],
                           data, rtol, atol, h, work, stats)
        if status != 0:
            return status, stats
        states[k + 1] = x
    return 0, stats


@njit(cache=True)
def _run_etdrk4(x, data, steps, substeps, torques, states, table, scratch):
    stats = np.zeros(2, dtype=np.int64)
    states[0] = x
    for k in range(steps):
        ops = table[table_index(x[0], table.shape[0])]
        status = etdrk4(None, x, 0.0, substeps, SAMPLE / substeps, torques[k], data, ops, scratch,
                        stats)
        if status != 0:
            return status, stats
        states[k + 1] = x
    return 0, stats


def run_etdrk4(fast, steps, substeps, table):
    """The B1-plant sequence with ETDRK4 (``table``: :func:`operator_table` of the step)."""
    r = fast.num_dof
    torques = np.array([torque_at(k) for k in range(steps)])
    states = np.zeros((steps + 1, 2 * r))
    status, stats = _run_etdrk4(np.zeros(2 * r), fast.data, steps, substeps, torques, states,
                                table, etd_scratch(2 * r))
    if status != 0:
        raise RuntimeError(f"ETDRK4 run failed with status {status}")
    return states, int(stats[0])


def run_compiled(fast, steps, rtol, atol):
    r = fast.num_dof
    x = np.zeros(2 * r)
    torques = np.array([torque_at(k) for k in range(steps)])
    states = np.zeros((steps + 1, 2 * r))
    status, stats = _run_compiled(x, fast.data, steps, rtol, atol, torques, states)
    if status != 0:
        raise RuntimeError(f"compiled run failed with status {status}")
    return states, int(stats[0])


def run_scipy(model, steps, rtol, atol, method="BDF"):
    r = model.num_dof
    x = np.zeros(2 * r)
    states = [x]
    nfev = 0
    for k in range(steps):
        u = torque_at(k)
        sol = scipy.integrate.solve_ivp(lambda t, y, u=u: model.torque_dynamics(t, y, u),
                                        (k * SAMPLE, (k + 1) * SAMPLE), x, method=method,
                                        rtol=rtol, atol=atol)
        nfev += sol.nfev
        x = sol.y[:, -1]
        states.append(x)
    return np.array(states), nfev


def timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), times, out


def machine() -> dict:
    import numba
    info = {"python": sys.version.split()[0], "numpy": np.__version__,
            "scipy": scipy.__version__, "numba": numba.__version__,
            "platform": platform.platform(), "processor": platform.processor(),
            "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
        info["loadavg_at_start"] = os.getloadavg()
    except OSError:
        pass
    return info


def b1_plant(quick: bool, repeats: int) -> dict:
    duration = 1.0 if quick else 10.0
    steps = int(round(duration / SAMPLE))
    model = model_with(5)
    fast = compile_model(model)
    run_compiled(fast, 2, 1e-6, 1e-9)                       # compile / load the cache
    reference, _ = run_compiled(fast, steps, 1e-11, 1e-14)
    ref_mid = midspans(model, reference)
    case = {"duration_s": duration, "sample_time_s": SAMPLE, "nodes": 5,
            "reference": "compiled DOPRI5 rtol 1e-11 atol 1e-14",
            "accuracy_measure": "max |midspan curvature - reference| over the run [1/m]",
            "reference_max_abs_midspan_curvature": float(np.max(np.abs(ref_mid)))}
    rows = []
    for rtol in (1e-4, 1e-6):
        atol = rtol * 1e-3
        wall, _, (states, nfev) = timed(lambda: run_compiled(fast, steps, rtol, atol), repeats)
        err = float(np.max(np.abs(midspans(model, states) - ref_mid)))
        rows.append({"method": "B1 compiled DOPRI5", "rtol": rtol, "wall_s": wall,
                     "realtime_factor": duration / wall, "rhs_evaluations": nfev,
                     "midspan_error": err})
    for substeps in (1, 2):
        # The operator table is made once per model and step, before the run (like
        # compile_model); its time is reported apart from the integration's.
        table_s, _, table = timed(lambda: operator_table(fast, SAMPLE / substeps, OPERATOR_POINTS), repeats)
        run_etdrk4(fast, 2, substeps, table)
        wall, _, (states, nfev) = timed(lambda: run_etdrk4(fast, steps, substeps, table), repeats)
        err = float(np.max(np.abs(midspans(model, states) - ref_mid)))
        rows.append({"method": f"B1 compiled ETDRK4 x{substeps}", "rtol": math.nan,
                     "wall_s": wall, "realtime_factor": duration / wall, "table_s": table_s,
                     "rhs_evaluations": nfev, "midspan_error": err})
    # B2: one run each (it is slow), at tolerances bracketing the B1 accuracies.
    for rtol in ((1e-3,) if quick else (1e-3, 1e-5)):
        atol = rtol * 1e-3
        wall, _, (states, nfev) = timed(lambda: run_scipy(model, steps, rtol, atol), 1)
        err = float(np.max(np.abs(midspans(model, states) - ref_mid)))
        rows.append({"method": "B2 NumPy RHS + solve_ivp BDF", "rtol": rtol, "wall_s": wall,
                     "realtime_factor": duration / wall, "rhs_evaluations": nfev,
                     "midspan_error": err})
    case["runs"] = rows
    case["b1_vs_b2_at_matched_accuracy"] = matched_ratios(rows)
    return case


def matched_ratios(rows: list[dict], key: str | None = None) -> list[dict]:
    """Speed-up at matched accuracy: for each B2 run, the fastest B1 run (with the same
    ``row[key]`` if given) at least as accurate, compared per simulated second (the runs may
    span different durations)."""
    ratios = []
    for b2 in (r for r in rows if r["method"].startswith("B2")):
        # Same plant and controller only: a B1 row with the ETDRK4 predictor runs another filter.
        ok = [r for r in rows if r["method"].startswith("B1") and r.get("predictor", "rk4") == "rk4"
              and (key is None or r[key] == b2[key]) and r["midspan_error"] <= b2["midspan_error"]]
        if ok:
            b1 = max(ok, key=lambda r: r["realtime_factor"])
            ratios.append({"b2_rtol": b2["rtol"], "b1_rtol": b1["rtol"], "b1_method": b1["method"],
                           **({key: b2[key]} if key else {}),
                           "speedup": b1["realtime_factor"] / b2["realtime_factor"],
                           "b1_error": b1["midspan_error"], "b2_error": b2["midspan_error"]})
    return ratios


def _loop_config(duration: float, backend: str, estimator: str, rtol: float, method: str = "DOP853",
                 integrator: str = "dopri5", substeps: int = 1, predictor: str = "rk4"):
    return load_config(preset="cho1995-fourbar", overrides=[
        f"simulation.duration={duration}", f'simulation.backend="{backend}"',
        f'controller.estimator="{estimator}"', f"simulation.rtol={rtol}",
        f"simulation.atol={rtol * 1e-3}", f'simulation.method="{method}"',
        f"simulation.settling_time={min(1.0, duration / 2)}",
        f'simulation.integrator="{integrator}"', f"simulation.substeps={substeps}",
        f'controller.predictor="{predictor}"'])


def _closed_loop(config) -> tuple[float, float, np.ndarray, int]:
    """(loop wall [s], design + loop wall [s], midspan curvatures (K, 2), RHS evaluations)."""
    import warnings

    from flexmech.control.digital import SamplingWarning
    from flexmech.experiments.fourbar_config import run_from_config
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SamplingWarning)      # 200 Hz < 2 x 143 Hz, known
        run = run_from_config(config, controller="noc-lqg")
    total = time.perf_counter() - start
    mid = np.column_stack([run.curvatures[k][:, run.midspan_nodes[k]] for k in ("coupler", "rocker")])
    return run.metrics["wall_time_s"], total, mid, int(run.metrics["rhs_evaluations"])


def b1_b2(quick: bool, repeats: int, skip_b2: bool) -> dict:
    duration = 2.0 if quick else 10.0
    case = {"duration_s": duration, "sample_time_s": SAMPLE, "nodes": 5,
            "what": "NOC-LQG closed loop, encoder + 2 midspan gauges, step to 2.4166 rad/s",
            "reference": "compiled loop at rtol 1e-10 atol 1e-13, same controller and noise",
            "accuracy_measure": "max |midspan curvature - reference| over the run [1/m]",
            "wall": "loop only (design excluded; design + loop reported as total_s)"}
    rows = []
    for estimator in ("nonlinear", "linear"):
        _closed_loop(_loop_config(0.05, "compiled", estimator, 1e-3))      # compile / load cache
        _, _, ref_mid, _ = _closed_loop(_loop_config(duration, "compiled", estimator, 1e-10))
        # DOPRI5 at three tolerances, then the exponential ETDRK4 plant (1 and 2 steps a
        # sample; rtol unused, reported as nan) and, for the nonlinear estimator, the ETDRK4
        # predictor too. The reference is the DOPRI5 rtol 1e-10 loop with the RK4 predictor:
        # an ETDRK4 predictor is a (slightly) different controller, so its rows also give
        # their distance to the loop with the same controller at rtol 1e-10.
        variants = [("dopri5", 1, "rk4", rtol) for rtol in (1e-3, 1e-4, 1e-6)]
        variants += [("etdrk4", sub, "rk4", math.nan) for sub in (1, 2)]
        if estimator == "nonlinear":
            variants += [("etdrk4", sub, "etdrk4", math.nan) for sub in (1, 2)]
            _, _, ref_etd, _ = _closed_loop(_loop_config(duration, "compiled", estimator, 1e-10,
                                                         predictor="etdrk4"))
        for integrator, substeps, predictor, rtol in variants:
            config = _loop_config(duration, "compiled", estimator, 1e-3 if math.isnan(rtol) else rtol,
                                  integrator=integrator, substeps=substeps, predictor=predictor)
            runs = [_closed_loop(config) for _ in range(repeats)]
            wall = statistics.median(r[0] for r in runs)
            name = f"B1 compiled loop, {estimator} predictor"
            if integrator == "etdrk4":
                name = f"B1 {estimator}/{predictor} predictor, ETDRK4 x{substeps}"
            row = {"method": name, "estimator": estimator, "integrator": integrator,
                   "substeps": substeps, "predictor": predictor,
                   "rtol": rtol, "wall_s": wall, "realtime_factor": duration / wall,
                   "total_s": statistics.median(r[1] for r in runs),
                   "rhs_evaluations": runs[0][3],
                   "midspan_error": float(np.max(np.abs(runs[0][2] - ref_mid)))}
            if predictor == "etdrk4":
                row["midspan_error_same_controller"] = float(np.max(np.abs(runs[0][2] - ref_etd)))
            rows.append(row)
        if not skip_b2:
            # B2: one run (it is slow), BDF as the thesis' Gear's method, at rtol 1e-3.
            b2_duration = min(duration, 2.0)
            wall, total, mid, nfev = _closed_loop(_loop_config(b2_duration, "plain", estimator, 1e-3,
                                                               method="BDF"))
            rows.append({"method": f"B2 NumPy + solve_ivp BDF, {estimator} predictor",
                         "estimator": estimator, "rtol": 1e-3, "duration_s": b2_duration,
                         "wall_s": wall, "realtime_factor": b2_duration / wall, "total_s": total,
                         "rhs_evaluations": nfev,
                         "midspan_error": float(np.max(np.abs(mid - ref_mid[:mid.shape[0]])))})
    case["runs"] = rows
    case["b1_vs_b2_at_matched_accuracy"] = matched_ratios(rows, key="estimator")
    return case


def b1_integrators(quick: bool, repeats: int) -> dict:
    """The B1-plant run integrated by CyRK (``nbsolve_ivp``, RK45 and DOP853, called once per
    sample from a compiled loop) against our compiled DOPRI5: the measurement behind writing
    our own integrator (issue 6 asks to prefer CyRK unless measured otherwise)."""
    try:
        from CyRK import nbsolve_ivp
    except ImportError:
        return {"skipped": "CyRK not installed (pip install -e '.[bench]')"}
    import CyRK

    @njit
    def cyrk_rhs(t, y, torque, data):
        out = np.empty_like(y)
        torque_rhs(y, torque, data, out)
        return out

    @njit
    def run_cyrk(x, data, steps, rtol, atol, torques, states, method):
        states[0] = x
        for k in range(steps):
            result = nbsolve_ivp(cyrk_rhs, (k * SAMPLE, (k + 1) * SAMPLE), x,
                                 args=(torques[k], data), rtol=rtol, atol=atol,
                                 rk_method=method, warnings=False)
            if not result.success:
                return 1
            x = result.y[:, -1].copy()
            states[k + 1] = x
        return 0

    duration = 1.0 if quick else 10.0
    steps = int(round(duration / SAMPLE))
    model = model_with(5)
    fast = compile_model(model)
    torques = np.array([torque_at(k) for k in range(steps)])
    reference, _ = run_compiled(fast, steps, 1e-11, 1e-14)
    ref_mid = midspans(model, reference)
    rows = []
    for rtol in (1e-4, 1e-6):
        atol = rtol * 1e-3
        wall, _, (states, nfev) = timed(lambda: run_compiled(fast, steps, rtol, atol), repeats)
        rows.append({"method": "flexmech DOPRI5 (step kept across samples)", "rtol": rtol,
                     "wall_s": wall, "rhs_evaluations": nfev,
                     "midspan_error": float(np.max(np.abs(midspans(model, states) - ref_mid)))})
        for name, method in (("CyRK RK45", 1), ("CyRK DOP853", 2)):
            states = np.zeros((steps + 1, 2 * fast.num_dof))
            start = time.perf_counter()
            run_cyrk(np.zeros(2 * fast.num_dof), fast.data, 2, rtol, atol, torques, states, method)
            compile_s = time.perf_counter() - start
            wall = timed(lambda: run_cyrk(np.zeros(2 * fast.num_dof), fast.data, steps, rtol, atol,
                                          torques, states, method), repeats)[0]
            rows.append({"method": name, "rtol": rtol, "wall_s": wall,
                         "first_call_s": compile_s,
                         "midspan_error": float(np.max(np.abs(midspans(model, states) - ref_mid)))})
    return {"duration_s": duration, "cyrk": CyRK.__version__, "runs": rows}


def rhs_costs(repeats: int, quick: bool) -> dict:
    nodes_list = [3, 5, 9, 17] if quick else [3, 5, 9, 17, 33]

    @njit
    def loop(x, data, out, reps):
        acc = 0.0
        for _ in range(reps):
            x[0] += 1e-12
            torque_rhs(x, 0.1, data, out)
            acc += out[-1]
        return acc

    rows = []
    for nodes in nodes_list:
        model = model_with(nodes)
        r = model.num_dof
        x = np.zeros(2 * r)
        x[0], x[r] = 0.3, 2.4
        x[1:r], x[r + 1:] = 0.01, 0.1
        row = {"nodes": nodes, "num_dof": r}
        plain_reps = 20
        row["plain_us"] = 1e6 * timed(lambda: [model.torque_dynamics(0, x, 0.1)
                                               for _ in range(plain_reps)], repeats)[0] / plain_reps
        for structured in (False, True):
            fast = compile_model(model, structured=structured)
            out = np.zeros(2 * r)
            loop(x.copy(), fast.data, out, 1)
            reps = 2000 if nodes < 20 else 300
            t = timed(lambda: loop(x.copy(), fast.data, out, reps), repeats)[0] / reps
            row["compiled_structured_us" if structured else "compiled_dense_us"] = 1e6 * t
        row["compiled_default_us"] = row["compiled_structured_us"] if \
            compile_model(model).structured else row["compiled_dense_us"]
        row["speedup_plain_over_compiled"] = row["plain_us"] / row["compiled_default_us"]
        rows.append(row)

    def slope(key, subset=None):
        sel = rows if subset is None else [r for r in rows if r["nodes"] in subset]
        n = np.log([r["nodes"] for r in sel])
        c = np.log([r[key] for r in sel])
        return float(np.polyfit(n, c, 1)[0])

    fits = {key: slope(key) for key in ("plain_us", "compiled_dense_us",
                                        "compiled_structured_us", "compiled_default_us")}
    big = [9, 17, 33] if not quick else [5, 9, 17]
    fits_large = {key: slope(key, big) for key in ("compiled_dense_us",
                                                    "compiled_structured_us")}
    return {"rows": rows, "exponent_vs_nodes_all": fits,
            f"exponent_vs_nodes_{big[0]}_{big[-1]}": fits_large}


def b5_wall(quick: bool) -> dict:
    """B1-plant wall time against nodes (rtol 1e-6) and against duration (5 nodes)."""
    rows = []
    duration = 0.25 if quick else 1.0
    for nodes in ([3, 5, 9] if quick else [3, 5, 9, 17]):
        fast = compile_model(model_with(nodes))
        steps = int(round(duration / SAMPLE))
        run_compiled(fast, 1, 1e-6, 1e-9)
        wall, _, (_, nfev) = timed(lambda: run_compiled(fast, steps, 1e-6, 1e-9), 3)
        rows.append({"nodes": nodes, "duration_s": duration, "wall_s": wall,
                     "rhs_evaluations": nfev})
    n = np.log([r["nodes"] for r in rows])
    exponent = float(np.polyfit(n, np.log([r["wall_s"] for r in rows]), 1)[0])
    fast = compile_model(model_with(5))
    by_duration = []
    for d in ((0.5, 1.0, 2.0) if quick else (1.0, 2.0, 5.0, 10.0)):
        steps = int(round(d / SAMPLE))
        wall, _, _ = timed(lambda: run_compiled(fast, steps, 1e-6, 1e-9), 3)
        by_duration.append({"duration_s": d, "wall_s": wall})
    exp_d = float(np.polyfit(np.log([r["duration_s"] for r in by_duration]),
                             np.log([r["wall_s"] for r in by_duration]), 1)[0])
    # The closed loop itself (B1, linear predictor: the nonlinear one's RK4 substeps grow with
    # the fastest mode, ~nodes^2, and make it impractical beyond 9 nodes), rtol 1e-3.
    closed = []
    for nodes in ([3, 5, 9] if quick else [3, 5, 9, 17]):
        config = load_config(preset="cho1995-fourbar", overrides=[
            f"coupler.nodes={nodes}", f"rocker.nodes={nodes}",
            f"sensors.gauge_nodes=[{(nodes - 1) // 2}, {(nodes - 1) // 2}]",
            f"simulation.duration={duration}", f"simulation.settling_time={duration / 2}",
            'simulation.backend="compiled"', 'controller.estimator="linear"',
            "simulation.rtol=1e-3", "simulation.atol=1e-6"])
        _closed_loop(config)
        runs = [_closed_loop(config) for _ in range(3)]
        closed.append({"nodes": nodes, "duration_s": duration,
                       "loop_wall_s": statistics.median(r[0] for r in runs),
                       "design_and_loop_s": statistics.median(r[1] for r in runs),
                       "rhs_evaluations": runs[0][3]})
    exp_closed = float(np.polyfit(np.log([r["nodes"] for r in closed]),
                                  np.log([r["loop_wall_s"] for r in closed]), 1)[0])
    return {"vs_nodes": rows, "wall_exponent_vs_nodes": exponent,
            "vs_duration": by_duration, "wall_exponent_vs_duration": exp_d,
            "closed_loop_vs_nodes": closed, "closed_loop_wall_exponent_vs_nodes": exp_closed}


@njit(cache=True)
def _steps_in_compiled_loop(refs, y, xhat, ctrl, plant, out, reps):
    """``reps`` steps, each at its own reference row (so the torque, the reference forces and
    the prediction change from step to step and no work can be hoisted out of the loop as
    invariant), from the same estimate and measurements."""
    total = 0.0
    for k in range(reps):
        status, u = noc_lqg_step_kernel(refs[k % refs.shape[0]], y, xhat, ctrl, plant, out)
        total += u + out[0]
    return total


def b4(repeats: int) -> dict:
    """One NOC-LQG step on the B1 controller (5 nodes, 36 scheduling angles, 3 channels)."""
    import warnings

    from flexmech.control.compiled_noc_lqg import compile_controller
    from flexmech.control.digital import SamplingWarning
    from flexmech.control.noc_lqg import NocLqgOptions, design_noc_lqg
    from flexmech.experiments.fourbar_loop import curvature_row
    from flexmech.simulation.trajectories import CrankSpeedReference
    model = model_with(5)
    n = 2 * model.num_dof
    C = np.array([np.eye(n)[0], curvature_row(model, "coupler", 2), curvature_row(model, "rocker", 2)])
    std = np.array([2 * math.pi / 4096 / math.sqrt(12), 2e-4, 2e-4])
    out = {"what": "one step at t = 0.1 s: schedule, NOC filter, LQ law, Kalman predictor, on "
                   "a reference row whose terms (rigid forces, torque, reference accelerations: "
                   "they depend on the reference alone) were computed before the step; "
                   "reference_row_us is their cost per sample, in one compiled call for 2000 "
                   "samples, as the loop computes them before it starts"}
    for name, estimator, predictor in (("nonlinear", "nonlinear", "rk4"),
                                       ("nonlinear-etdrk4", "nonlinear", "etdrk4"),
                                       ("linear", "linear", "rk4")):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            ctrl = design_noc_lqg(model, CrankSpeedReference(2.4166), C, std, sample_time=SAMPLE,
                                  options=NocLqgOptions(estimator=estimator, predictor=predictor))
        design = time.perf_counter() - start
        fast = compile_controller(ctrl)
        xhat = ctrl.reset(np.zeros(n))
        xhat[n // 2] = 2.4166
        y = C @ xhat
        ref = fast.references(np.array([0.1]))[0]
        nxt = np.empty(n)
        noc_lqg_step(ref, y, xhat, fast.data, fast.plant.data, nxt)
        refs = fast.references(0.1 + SAMPLE * np.arange(200))
        _steps_in_compiled_loop(refs, y, xhat, fast.data, fast.plant.data, nxt, 2)
        plain = timed(lambda: [ctrl.step(0.1, y, xhat) for _ in range(10)], repeats)[0] / 10
        reps = 2000
        kernel = timed(lambda: [noc_lqg_step(ref, y, xhat, fast.data, fast.plant.data, nxt)
                                for _ in range(reps)], repeats)[0] / reps
        wrapper = timed(lambda: [fast.step(0.1, y, xhat) for _ in range(reps // 10)],
                        repeats)[0] / (reps // 10)
        inner = timed(lambda: _steps_in_compiled_loop(refs, y, xhat, fast.data, fast.plant.data,
                                                      nxt, reps), repeats)[0] / reps
        rows = fast.references(0.1 + SAMPLE * np.arange(reps))
        row = timed(lambda: reference_rows(rows, fast.data, fast.plant.data), repeats)[0] / reps
        out[name] = {"plain_step_from_python_us": 1e6 * plain,
                          "compiled_kernel_from_python_us": 1e6 * kernel,
                          "compiled_wrapper_from_python_us": 1e6 * wrapper,
                          "compiled_step_in_compiled_loop_us": 1e6 * inner,
                          "reference_row_us": 1e6 * row,
                          "speedup_plain_over_compiled_loop": plain / inner,
                          "predictor_substeps": ctrl.predictor_substeps, "design_s": design}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1 s runs, fewer sizes")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--json-only", action="store_true")
    parser.add_argument("--skip", nargs="*", default=[],
                        help="cases to skip: B1 (B1 and B2), B2, B1-plant, B1-integrators, B4, B5, B6")
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    result = {"machine": machine(), "repeats": repeats, "quick": args.quick}
    if "B1" not in args.skip:
        result["B1_B2"] = b1_b2(args.quick, repeats, "B2" in args.skip)
    if "B1-plant" not in args.skip:
        result["B1_plant"] = b1_plant(args.quick, repeats)
    if "B1-integrators" not in args.skip:
        result["B1_integrators"] = b1_integrators(args.quick, repeats)
    if "B5" not in args.skip:
        result["B5_rhs"] = rhs_costs(repeats, args.quick)
        result["B5_wall"] = b5_wall(args.quick)
    if "B4" not in args.skip:
        result["B4"] = b4(repeats)
    if "B6" not in args.skip:
        from startup import b6  # bench/startup.py: the real command, cold and warm
        result["B6"] = b6()
    result["machine"]["loadavg_at_end"] = os.getloadavg()
    if not args.json_only:
        print(table(result))
    print(json.dumps(result, indent=1))
    return 0


def _runs_table(runs: list[dict], width: int, *, total: bool) -> list[str]:
    """Rows of a B1/B2 table: method, rtol, wall, real-time factor, (total), RHS evals, error."""
    extra = f" {'total [s]':>9s}" if total else ""
    lines = [f"  {'method':{width}s} {'rtol':>7s} {'wall [s]':>10s} {'x real time':>11s}{extra} "
             f"{'RHS evals':>10s} {'midspan err':>12s}"]
    for r in runs:
        extra = f" {r['total_s']:9.2f}" if total else ""
        lines.append(f"  {r['method']:{width}s} {r['rtol']:7.0e} {r['wall_s']:10.4f} "
                     f"{r['realtime_factor']:11.1f}{extra} {r['rhs_evaluations']:10d} "
                     f"{r['midspan_error']:12.2e}")
    return lines


def _matched_line(q: dict, prefix: str, b2: str) -> str:
    """One line of ``matched_ratios``: which B1 run, how much faster than B2, both errors."""
    return (f"  {prefix}{q['b1_method']} (rtol {q['b1_rtol']:.0e}) vs {b2}: {q['speedup']:.0f}x "
            f"faster, errors {q['b1_error']:.1e} vs {q['b2_error']:.1e} 1/m")


def table(result: dict) -> str:
    lines = ["flexmech benchmarks (medians; see JSON below for everything)", ""]
    if "B1_B2" in result:
        c = result["B1_B2"]
        lines.append(f"B1/B2  NOC-LQG closed loop, 5 nodes, {c['duration_s']:g} s simulated at 200 Hz")
        lines += _runs_table(c["runs"], 44, total=True)
        lines += [_matched_line(q, f"{q['estimator']}: ", "B2")
                  for q in c["b1_vs_b2_at_matched_accuracy"]]
    if "B1_plant" in result:
        c = result["B1_plant"]
        lines.append(f"B1-plant  plant alone, held torque, {c['duration_s']:g} s simulated")
        lines += _runs_table(c["runs"], 32, total=False)
        lines += [_matched_line(q, "", f"B2 (rtol {q['b2_rtol']:.0e})")
                  for q in c["b1_vs_b2_at_matched_accuracy"]]
    if "B1_integrators" in result and "runs" in result["B1_integrators"]:
        c = result["B1_integrators"]
        lines += ["", f"B1-integrators  plant alone, {c['duration_s']:g} s: our DOPRI5 vs CyRK {c['cyrk']}"]
        for r in c["runs"]:
            lines.append(f"  {r['method']:44s} {r['rtol']:7.0e} {r['wall_s']:9.4f} s  "
                         f"midspan err {r['midspan_error']:9.2e}")
    if "B5_rhs" in result:
        lines += ["", "B5  RHS cost [us] vs nodes per flexible link"]
        lines.append(f"  {'nodes':>5s} {'r':>4s} {'plain':>10s} {'dense':>8s} {'Woodbury':>9s} "
                     f"{'plain/compiled':>15s}")
        for r in result["B5_rhs"]["rows"]:
            lines.append(f"  {r['nodes']:5d} {r['num_dof']:4d} {r['plain_us']:10.1f} "
                         f"{r['compiled_dense_us']:8.2f} {r['compiled_structured_us']:9.2f} "
                         f"{r['speedup_plain_over_compiled']:15.0f}")
        for key, value in result["B5_rhs"].items():
            if key.startswith("exponent"):
                lines.append(f"  {key}: " + ", ".join(f"{k} {v:.2f}" for k, v in value.items()))
        w = result["B5_wall"]
        lines.append(f"  plant wall time exponent vs nodes {w['wall_exponent_vs_nodes']:.2f}, "
                     f"vs duration {w['wall_exponent_vs_duration']:.2f}")
        lines.append("  closed loop (linear predictor, rtol 1e-3): " + ", ".join(
            f"{r['nodes']} nodes {r['loop_wall_s']:.3f} s" for r in w["closed_loop_vs_nodes"])
            + f"; exponent {w['closed_loop_wall_exponent_vs_nodes']:.2f}")
    if "B4" in result:
        lines += ["", "B4  NOC-LQG step [us]: plain from Python / compiled from Python / compiled in a "
                      "compiled loop / its reference row, computed before the run"]
        for est in ("nonlinear", "nonlinear-etdrk4", "linear"):
            b = result["B4"][est]
            lines.append(f"  {est:16s} {b['plain_step_from_python_us']:9.0f} "
                         f"{b['compiled_kernel_from_python_us']:9.1f} "
                         f"{b['compiled_step_in_compiled_loop_us']:9.2f} "
                         f"{b['reference_row_us']:9.2f}   "
                         f"({b['speedup_plain_over_compiled_loop']:.0f}x)")
    if "B6" in result:
        from startup import table as startup_table
        lines += ["", startup_table(result["B6"])]
    m = result["machine"]
    lines += ["", f"machine: {m.get('cpu', m['processor'])}, {m['cpus']} cpus, load "
                  f"{m.get('loadavg_at_start')} -> {m.get('loadavg_at_end')}", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
