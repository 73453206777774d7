"""The compiled path of another version against this one, in the same run. Not a test.

Usage::

    python bench/compiled_bench.py                      # against the patched-Numba build
    python bench/compiled_bench.py --old-rev <rev> --repeats 3 --duration 10
    python bench/compiled_bench.py --out bench/last_compiled_bench.txt

The other version's ``src`` is taken by ``git archive <rev> src`` into a temporary folder; every
measurement runs in a fresh subprocess with ``PYTHONPATH`` on one version's ``src`` and its own
``NUMBA_CACHE_DIR``, the two versions interleaved (old, new, old, new, ...) so that a change of
the machine's load hits both. Measured, for each version:

* **cold**: ``flexmech simulate --preset cho1995-fourbar --controller noc-lqg --backend compiled
  --duration 1.5`` with an empty kernel cache: CPU seconds (user + system of the process, all
  compilation included) and wall time;
* **warm**: the same command again on the cache the cold run left: wall and CPU seconds, and
  where the warm process spends its time (``cProfile``, the largest cumulative entries);
* **B1**: the NOC-LQG closed loop of ``bench/run.py`` (``run_from_config``, compiled backend,
  DOPRI5 at rtol 1e-6), the loop's own wall time, nonlinear (RK4) and linear predictor;
* **B4**: one compiled NOC-LQG step called from Python (``noc_lqg_step``), per step;
* **B5**: the compiled right-hand side's cost, the wall time of the compiled DOPRI5 on the
  held torque sequence of ``bench/run.py`` divided by its RHS evaluations, at 5, 9 and 17 nodes
  per flexible link (17 nodes: the dense Cholesky and the Woodbury solve).

Timings are the best of ``--repeats`` runs in a worker, and of ``--rounds`` workers a version,
alternated (the minimum is the least disturbed by other load on a shared machine, whose speed
drifts by up to 2x within minutes); the CPU seconds of a cold compile are the median. The new
side is this working tree: do not edit its ``src`` during a run (the kernel cache folder is
one per version of the sources, so a later worker would compile again).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

#: The last commit whose kernels patched Numba's internals (its ``_kernels.py``): the build the
#: redesign of the compiled half is measured against.
OLD_REV = "5580252"
COMMAND = ["simulate", "--preset", "cho1995-fourbar", "--controller", "noc-lqg",
           "--backend", "compiled", "--duration", "1.5"]
SAMPLE = 0.005


# ----------------------------------------------------------------------------- worker side
def _first(*paths: str):
    """The first of ``module:name`` that imports: the old and the new tree name some modules
    differently (the simulator's layers were split after the old build)."""
    import importlib
    for path in paths:
        module, name = path.split(":")
        try:
            return getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError):
            continue
    raise ImportError(f"none of {paths}")


def _torque_at(k: int) -> float:
    t = k * SAMPLE
    return 0.4 * (1.0 - math.exp(-t)) + 0.15 * math.sin(2 * math.pi * 7.0 * t)


def _model(nodes: int):
    from flexmech.io.config import load_config
    from flexmech.mechanisms.fourbar.dynamics import FourBarModel
    from flexmech.mechanisms.fourbar.geometry import from_config
    cfg = load_config(preset="cho1995-fourbar",
                      overrides=[f"coupler.nodes={nodes}", f"rocker.nodes={nodes}"])
    return FourBarModel(from_config(cfg))


def _b1(duration: float, repeats: int) -> dict:
    import warnings

    from flexmech.control.digital import SamplingWarning
    from flexmech.io.config import load_config
    run_from_config = _first("flexmech.experiments.fourbar_config:run_from_config",
                             "flexmech.simulation.fourbar_loop:run_from_config")
    out = {}
    for estimator in ("nonlinear", "linear"):
        def config(d, estimator=estimator):
            return load_config(preset="cho1995-fourbar", overrides=[
                f"simulation.duration={d}", 'simulation.backend="compiled"',
                f'controller.estimator="{estimator}"', "simulation.rtol=1e-06",
                "simulation.atol=1e-09", f"simulation.settling_time={min(1.0, d / 2)}"])
        walls = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            run_from_config(config(duration), controller="noc-lqg")        # load the cache
            for _ in range(repeats):
                run = run_from_config(config(duration), controller="noc-lqg")
                walls.append(float(run.metrics["wall_time_s"]))
        out[estimator] = {"loop_wall_s": min(walls), "runs_s": walls,
                          "rhs_evaluations": int(run.metrics["rhs_evaluations"])}
    return out


def _b4(repeats: int) -> dict:
    import warnings

    import numpy as np

    from flexmech.control.compiled_noc_lqg import compile_controller, noc_lqg_step
    from flexmech.control.digital import SamplingWarning
    from flexmech.control.noc_lqg import NocLqgOptions, design_noc_lqg
    curvature_row = _first("flexmech.experiments.fourbar_loop:curvature_row",
                           "flexmech.simulation.fourbar_loop:curvature_row")
    from flexmech.simulation.trajectories import CrankSpeedReference
    model = _model(5)
    n = 2 * model.num_dof
    C = np.array([np.eye(n)[0], curvature_row(model, "coupler", 2),
                  curvature_row(model, "rocker", 2)])
    std = np.array([2 * math.pi / 4096 / math.sqrt(12), 2e-4, 2e-4])
    out = {}
    for estimator in ("nonlinear", "linear"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            ctrl = design_noc_lqg(model, CrankSpeedReference(2.4166), C, std, sample_time=SAMPLE,
                                  options=NocLqgOptions(estimator=estimator))
        fast = compile_controller(ctrl)
        xhat = ctrl.reset(np.zeros(n))
        xhat[n // 2] = 2.4166
        y = C @ xhat
        ref = fast.references(np.array([0.1]))[0]
        nxt = np.empty(n)
        noc_lqg_step(ref, y, xhat, fast.data, fast.plant.data, nxt)
        reps = 2000 if estimator == "linear" else 300
        best = math.inf
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(reps):
                noc_lqg_step(ref, y, xhat, fast.data, fast.plant.data, nxt)
            best = min(best, (time.perf_counter() - start) / reps)
        out[estimator] = {"step_from_python_us": 1e6 * best, "u_check": float(nxt[0])}
    return out


def _b5(repeats: int) -> dict:
    import numpy as np

    from flexmech.mechanisms.fourbar.compiled import compile_model
    dopri5 = _first("flexmech.integrators.dopri5:dopri5",
                    "flexmech.simulation.integrators:dopri5")
    # None, "the four-bar's own RHS", once its module has taught the integrators so
    fourbar_torque_rhs = _first("flexmech.mechanisms.fourbar.terms:fourbar_torque_rhs",
                                "flexmech.simulation.integrators:fourbar_torque_rhs")
    steps = 100                                   # 0.5 s of the held torque sequence
    out = {}
    for nodes, structured in ((5, None), (9, None), (17, False), (17, True)):
        model = _model(nodes)
        fast = compile_model(model, structured=structured)
        r = fast.num_dof
        best = math.inf
        for rep in range(repeats + 1):
            x = np.zeros(2 * r)
            work = np.zeros((8, 2 * r))
            stats = np.zeros(3, dtype=np.int64)
            h = 0.0
            start = time.perf_counter()
            for k in range(steps):
                status, h = dopri5(fourbar_torque_rhs, x, k * SAMPLE, (k + 1) * SAMPLE,
                                   _torque_at(k), fast.data, 1e-6, 1e-9, h, work, stats)
                if status != 0:
                    raise RuntimeError(f"DOPRI5 failed with status {status}")
            wall = time.perf_counter() - start
            if rep:                                # the first run loads the kernels
                best = min(best, wall / int(stats[0]))
        kind = {None: "default", False: "dense", True: "woodbury"}[structured]
        out[f"{nodes} nodes {kind}"] = {"rhs_us": 1e6 * best, "num_dof": r,
                                        "rhs_evaluations": int(stats[0]),
                                        "final_crank_angle": float(x[0])}
    return out


def worker(task: str, repeats: int, duration: float) -> dict:
    if task == "b1":
        return _b1(duration, repeats)
    if task == "b4":
        return _b4(repeats)
    if task == "b5":
        return _b5(repeats)
    raise ValueError(task)


# ----------------------------------------------------------------------------- driver side
def _env(src: str, cache: str) -> dict:
    env = dict(os.environ, PYTHONPATH=src, NUMBA_CACHE_DIR=cache)
    env.pop("NUMBA_OPT", None)
    return env


def _timed_process(command: list[str], env: dict) -> tuple[float, float, subprocess.CompletedProcess]:
    """``(wall s, CPU s of the child: user + system, result)``."""
    before = os.times()
    start = time.perf_counter()
    proc = subprocess.run(command, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = os.times()
    cpu = (after.children_user - before.children_user) + (after.children_system
                                                         - before.children_system)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({proc.returncode}): {proc.stderr[-3000:]}")
    return wall, cpu, proc


def _cli(src: str, cache: str, out: str, extra: list[str] | None = None):
    command = [sys.executable, *(extra or []), "-m", "flexmech", *COMMAND, "--out", out, "--json"]
    return _timed_process(command, _env(src, cache))


def _warm_profile(src: str, cache: str, out: str, top: int = 12) -> list[dict]:
    """The largest cumulative entries of ``cProfile`` on one warm command."""
    import pstats
    stats_file = os.path.join(out, "warm.prof")
    _cli(src, cache, out, extra=["-m", "cProfile", "-o", stats_file])
    stats = pstats.Stats(stats_file)
    rows = []
    for (filename, line, name), (_, _, _, cumulative, _) in stats.stats.items():
        rows.append({"function": f"{os.path.basename(filename)}:{line}({name})",
                     "cumulative_s": cumulative})
    rows.sort(key=lambda r: -r["cumulative_s"])
    return rows[:top]


def _run_worker(src: str, cache: str, task: str, repeats: int, duration: float) -> dict:
    command = [sys.executable, os.path.abspath(__file__), "--worker", task,
               "--repeats", str(repeats), "--duration", str(duration)]
    _, _, proc = _timed_process(command, _env(src, cache))
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _best(runs: list[dict]) -> dict:
    """One worker result from several: each time (a key ending in ``_s`` or ``_us``) the
    smallest of the runs, every other entry the first run's."""
    first = runs[0]
    if not isinstance(first, dict):
        return first
    return {key: (min(run[key] for run in runs) if key.endswith(("_s", "_us"))
                  else _best([run[key] for run in runs])) for key in first}


def compare(old_src: str, new_src: str, *, repeats: int, duration: float, cold_runs: int,
            rounds: int = 1, progress=None) -> dict:
    sides = {"old": old_src, "new": new_src}
    result = {side: {"src": src} for side, src in sides.items()}
    progress = progress or (lambda result: None)
    with tempfile.TemporaryDirectory() as root:
        caches = {side: os.path.join(root, f"cache-{side}") for side in sides}
        out = os.path.join(root, "out")
        os.makedirs(out)
        cold = {side: [] for side in sides}
        for k in range(cold_runs):
            for side, src in sides.items():
                cache = caches[side] if k == 0 else os.path.join(root, f"cold-{side}-{k}")
                wall, cpu, _ = _cli(src, cache, out)
                cold[side].append({"wall_s": wall, "cpu_s": cpu})
        for side in sides:
            cpu = [c["cpu_s"] for c in cold[side]]
            result[side]["cold"] = {"cpu_s": statistics.median(cpu),
                                    "wall_s": statistics.median(c["wall_s"] for c in cold[side]),
                                    "runs": cold[side]}
        progress(result)
        warm = {side: [] for side in sides}
        for _ in range(repeats):
            for side, src in sides.items():
                wall, cpu, _ = _cli(src, caches[side], out)
                warm[side].append({"wall_s": wall, "cpu_s": cpu})
        for side in sides:
            result[side]["warm"] = {"wall_s": min(w["wall_s"] for w in warm[side]),
                                    "cpu_s": min(w["cpu_s"] for w in warm[side]),
                                    "runs": warm[side]}
        progress(result)
        for task in ("b1", "b4", "b5"):
            runs = {side: [] for side in sides}
            for _ in range(rounds):          # alternated, so that a slow spell hits both
                for side, src in sides.items():
                    runs[side].append(_run_worker(src, caches[side], task, repeats, duration))
            for side in sides:
                result[side][task] = _best(runs[side])
            progress(result)
        for side, src in sides.items():
            result[side]["warm"]["profile"] = _warm_profile(src, caches[side], out)
        progress(result)
    return result


def _ratio(new: float, old: float) -> str:
    return f"{new / old:6.3f}" if old else "   n/a"


def table(result: dict, old_rev: str) -> str:
    old, new = result["old"], result["new"]
    lines = [f"compiled path: old = {old_rev} (git archive), new = this tree; ratio = new / old",
             f"{'measure':<44}{'old':>12}{'new':>12}{'ratio':>8}"]

    def row(name, a, b, unit):
        if a is None or b is None:
            return
        lines.append(f"{name:<44}{a:>10.3f}{unit:>2}{b:>10.3f}{unit:>2}{_ratio(b, a):>8}")

    def get(side, *keys):
        value = side
        for key in keys:
            if not isinstance(value, dict) or key not in value:
                return None
            value = value[key]
        return value

    for label, keys in (("cold NOC-LQG simulate, CPU (median)", ("cold", "cpu_s")),
                        ("cold NOC-LQG simulate, wall (median)", ("cold", "wall_s")),
                        ("warm NOC-LQG simulate, wall (best)", ("warm", "wall_s")),
                        ("warm NOC-LQG simulate, CPU (best)", ("warm", "cpu_s"))):
        row(label, get(old, *keys), get(new, *keys), "s")
    for est in ("nonlinear", "linear"):
        row(f"B1 loop wall, {est} predictor", get(old, "b1", est, "loop_wall_s"),
            get(new, "b1", est, "loop_wall_s"), "s")
    for est in ("nonlinear", "linear"):
        row(f"B4 step from Python, {est}", get(old, "b4", est, "step_from_python_us"),
            get(new, "b4", est, "step_from_python_us"), "us")
    for key in get(old, "b5") or {}:
        row(f"B5 RHS, {key}", get(old, "b5", key, "rhs_us"), get(new, "b5", key, "rhs_us"), "us")
    for side in ("old", "new"):
        profile = get(result[side], "warm", "profile")
        if profile:
            lines.append(f"warm profile ({side}), largest cumulative:")
            for entry in profile:
                lines.append(f"    {entry['cumulative_s']:8.3f} s  {entry['function']}")
    return "\n".join(lines)


def _archive(rev: str, root: str) -> str:
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    archive = subprocess.run(["git", "-C", repo, "archive", rev, "src"], capture_output=True,
                             check=True).stdout
    subprocess.run(["tar", "-x", "-C", root], input=archive, check=True)
    return os.path.join(root, "src")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old-rev", default=OLD_REV)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cold-runs", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=3,
                        help="B1, B4, B5: workers per version, alternated; the best of them")
    parser.add_argument("--duration", type=float, default=10.0, help="B1 simulated time [s]")
    parser.add_argument("--out", help="also write the table and the JSON to this file")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.worker, args.repeats, args.duration)))
        return 0
    new_src = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "src")
    def report(result: dict) -> str:
        result["machine"] = {"cpus": os.cpu_count(), "load_average": os.getloadavg(),
                             "python": sys.version.split()[0]}
        text = table(result, args.old_rev) + "\n\n" + json.dumps(result, indent=1)
        if args.out:                              # rewritten after every phase
            with open(args.out, "w") as f:
                f.write(text + "\n")
        return text

    with tempfile.TemporaryDirectory() as root:
        old_src = _archive(args.old_rev, root)
        for src in (old_src, new_src):    # the bytecode a pip install writes, in both trees
            subprocess.run([sys.executable, "-m", "compileall", "-q", src], check=True,
                           stdout=subprocess.DEVNULL)
        result = compare(old_src, new_src, repeats=args.repeats, duration=args.duration,
                         cold_runs=args.cold_runs, rounds=args.rounds, progress=report)
    print(report(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
