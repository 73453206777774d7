"""B6 (issue 6): start-up time of the real ``flexmech simulate`` command. Not part of the tests.

Usage::

    python bench/startup.py                 # all cases, medians of 3, table + JSON
    python bench/startup.py --repeats 1 --cases noc-lqg-compiled --json-only
    python bench/startup.py --compile-profile noc-lqg-compiled   # per-kernel Numba compile times
    python bench/startup.py --instructions noc-lqg-compiled      # instructions of a cold run

Every timing is the wall time of a fresh process running the command as a user would
(``python -m flexmech simulate ... --out TMP --json``, the same entry point as the ``flexmech``
script). *Cold*: each repeat gets a new, empty ``NUMBA_CACHE_DIR``, so every Numba kernel the
command needs is compiled (the first run after a fresh install). *Warm*: the same command again
with the cache that the cold run left. Python's own bytecode cache is warm in both (``pip install``
writes it). Also reported: ``python -X importtime`` top offenders of the warm command (what
the import of the command costs before any work) and, with ``--compile-profile``, which kernels
Numba compiles for one command and how long each takes (Numba's public events,
``numba.core.event``: ``numba:compile`` for each kernel's time with and without the kernels it
compiles on the way, ``numba:llvm_lock`` for the part spent in LLVM, ``numba:run_pass`` for each
compiler pass's own part); with ``--instructions``, the instructions one cold command
executes under valgrind's cachegrind, a count that does not drift with the machine's speed.

``b6()`` returns the same dictionary for ``bench/run.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

#: The commands timed: name -> arguments after ``flexmech``. ``--out`` and ``--json`` are added.
CASES = {
    # 0.2 s: on the 17-node truth plant the torque is still saturated for 0.05 s after the
    # start (40 % of the samples in [0.025, 0.05] s), which the command refuses as lost
    # tracking; after 0.1 s it is within the command's limits.
    "noc-lqg-compiled": ["simulate", "--preset", "cho1995-fourbar", "--controller", "noc-lqg",
                         "--backend", "compiled", "--duration", "0.2",
                         "--set", "simulation.settling_time=0.1"],
    "open-loop-plain": ["simulate", "--preset", "cho1995-fourbar", "--duration", "0.05"],
    "open-loop-compiled": ["simulate", "--preset", "cho1995-fourbar", "--duration", "0.05",
                           "--backend", "compiled"],
}

#: Targets [s]: the cold command's wall time (issue 6), the warm one's (issue 17; 2 s in issue 6).
COLD_TARGET, WARM_TARGET = 10.0, 1.5

_PROFILE_SCRIPT = """
import json, sys, time
from numba.core import event

records = []
frames = []      # open events, innermost last: [kind, label, start, time of nested events, record]


class _Listener(event.Listener):
    def on_start(self, ev):
        if ev.kind == "numba:compile":
            disp = ev.data["dispatcher"]
            record = {"function": getattr(disp, "__qualname__", str(disp)),
                      "module": getattr(getattr(disp, "py_func", None), "__module__", "?"),
                      "signature": str(ev.data["args"]), "nested": bool(frames),
                      "llvm_s": 0.0, "passes_s": {}}
            frames.append([ev.kind, None, time.perf_counter(), 0.0, record])
        else:
            label = ev.data["name"].split(" [")[0] if ev.kind == "numba:run_pass" else None
            owner = next((f[4] for f in reversed(frames) if f[0] == "numba:compile"), None)
            frames.append([ev.kind, label, time.perf_counter(), 0.0, owner])

    def on_end(self, ev):
        kind, label, start, nested, record = frames.pop()
        total = time.perf_counter() - start
        if frames:
            frames[-1][3] += total
        if record is None:
            return
        if kind == "numba:compile":
            record["total_s"] = total
            records.append(record)
        elif kind == "numba:llvm_lock":
            if not any(f[0] == kind for f in frames):      # LLVM's lock is re-entrant
                record["llvm_s"] += total
        else:       # a compiler pass, without its nested passes, compiles and LLVM work
            record["passes_s"][label] = record["passes_s"].get(label, 0.0) + total - nested


for kind in ("numba:compile", "numba:run_pass", "numba:llvm_lock"):
    event.register(kind, _Listener())
from flexmech.cli import main
code = main(sys.argv[2:])
for record in records:
    record["self_s"] = record["llvm_s"] + sum(record["passes_s"].values())
with open(sys.argv[1], "w") as f:
    json.dump({"records": records, "cpu_s": time.process_time()}, f)
sys.exit(code)
"""


def _run(args: list[str], env: dict, out_dir: str, extra: list[str] | None = None
         ) -> tuple[float, subprocess.CompletedProcess]:
    command = [sys.executable, *(extra or []), "-m", "flexmech", *args, "--out", out_dir,
               "--json"]
    start = time.perf_counter()
    proc = subprocess.run(command, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return elapsed, proc


def time_case(name: str, repeats: int) -> dict:
    """Cold and warm wall times of one case, ``repeats`` each (a fresh cache per cold run)."""
    cold, warm = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
            env = dict(os.environ, NUMBA_CACHE_DIR=cache)
            cold.append(_run(CASES[name], env, out)[0])
            if not warm:   # the warm runs reuse the cache of the first cold run
                warm = [_run(CASES[name], env, out)[0] for _ in range(repeats)]
    return {"command": "flexmech " + " ".join(CASES[name]) + " --out TMP --json",
            "cold_s": statistics.median(cold), "warm_s": statistics.median(warm),
            "cold_runs_s": cold, "warm_runs_s": warm,
            "cold_target_met": statistics.median(cold) <= COLD_TARGET,
            "warm_target_met": statistics.median(warm) <= WARM_TARGET}


def import_offenders(name: str, top: int = 15) -> dict:
    """``python -X importtime`` of the warm command: total import time and the modules with the
    largest cumulative time among the top-level imports of third-party packages, plus the largest
    self times."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        _run(CASES[name], env, out)                      # warm the cache first
        _, proc = _run(CASES[name], env, out, extra=["-X", "importtime"])
    rows = []
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        self_us, cumulative_us, module = line[len("import time:"):].split("|")
        depth = (len(module) - len(module.lstrip())) // 2
        rows.append((int(self_us), int(cumulative_us), module.strip(), depth))
    top_level = [r for r in rows if r[3] <= 1]
    packages: dict[str, int] = {}
    for self_us, _, module, _ in rows:
        root = module.split(".")[0]
        packages[root] = packages.get(root, 0) + self_us
    return {
        "total_import_s": sum(r[0] for r in rows) / 1e6,
        "by_package_s": dict(sorted(((k, v / 1e6) for k, v in packages.items()),
                                    key=lambda kv: -kv[1])[:top]),
        "top_cumulative": [{"module": m, "cumulative_s": c / 1e6}
                           for _, c, m, _ in sorted(top_level, key=lambda r: -r[1])[:top]],
        "top_self": [{"module": m, "self_s": s / 1e6}
                     for s, _, m, _ in sorted(rows, key=lambda r: -r[0])[:top]],
    }


def compile_profile(name: str) -> dict:
    """Which Numba kernels one cold command compiles, and how long each takes."""
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        records_file = os.path.join(out, "compile.json")
        command = [sys.executable, "-c", _PROFILE_SCRIPT, records_file, *CASES[name],
                   "--out", out, "--json"]
        start = time.perf_counter()
        proc = subprocess.run(command, env=env, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
        if proc.returncode != 0:
            raise RuntimeError(f"compile profile of {name} failed: {proc.stderr[-2000:]}")
        with open(records_file) as f:
            profile = json.load(f)
    records = profile["records"]
    top = [r for r in records if not r["nested"]]
    return {"wall_s": elapsed, "cpu_s": profile["cpu_s"],
            "compiled_total_s": sum(r["total_s"] for r in top),
            "llvm_total_s": sum(r["llvm_s"] for r in records),
            "kernels": sorted(records, key=lambda r: -r["self_s"])}


def instructions(name: str) -> dict:
    """The instructions one cold run of ``name`` executes (``valgrind --tool=cachegrind``):
    unlike its wall time, the count does not drift with the machine's speed, so two versions
    of the code can be compared in one run each. Under valgrind the command runs ~30x slower
    (5-7 minutes here) and compiles for the CPU valgrind reports, with an empty cache."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        raise SystemExit("--instructions needs valgrind on PATH (e.g. apt install valgrind)")
    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as out:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        command = [valgrind, "--tool=cachegrind", "--cache-sim=no",
                   f"--cachegrind-out-file={os.path.join(out, 'cachegrind.out')}",
                   sys.executable, "-m", "flexmech", *CASES[name], "--out", out, "--json"]
        start = time.perf_counter()
        proc = subprocess.run(command, env=env, capture_output=True, text=True)
        elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{name} under valgrind failed: {proc.stderr[-2000:]}")
    match = re.search(r"I\s+refs:\s+([\d,]+)", proc.stderr)
    return {"case": name, "instructions": int(match.group(1).replace(",", "")),
            "wall_under_valgrind_s": elapsed}


def machine() -> dict:
    import numba
    return {"python": sys.version.split()[0], "numba": numba.__version__,
            "cpus": os.cpu_count(), "loadavg_at_start": os.getloadavg()}


def b6(repeats: int = 3, cases: tuple[str, ...] | None = None) -> dict:
    """Cold/warm medians of every case, and the import offenders of the first one."""
    result = {"machine": machine(), "repeats": repeats,
              "targets_s": {"cold": COLD_TARGET, "warm": WARM_TARGET}, "cases": {}}
    names = list(cases or CASES)
    for name in names:
        result["cases"][name] = time_case(name, repeats)
    result["imports"] = import_offenders(names[0])
    result["machine"]["loadavg_at_end"] = os.getloadavg()
    return result


def table(result: dict) -> str:
    lines = [f"B6 start-up (medians of {result['repeats']}; load "
             f"{result['machine']['loadavg_at_start'][0]:.1f} -> "
             f"{result['machine']['loadavg_at_end'][0]:.1f})",
             f"  {'case':20s} {'cold [s]':>9s} {'warm [s]':>9s}"]
    for name, case in result["cases"].items():
        lines.append(f"  {name:20s} {case['cold_s']:9.2f} {case['warm_s']:9.2f}")
    imports = result["imports"]
    lines.append(f"  import of the command: {imports['total_import_s']:.2f} s; by package:")
    for package, seconds in list(imports["by_package_s"].items())[:8]:
        lines.append(f"    {package:24s} {seconds:6.3f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", nargs="*", choices=list(CASES), default=None)
    parser.add_argument("--json-only", action="store_true")
    parser.add_argument("--compile-profile", choices=list(CASES),
                        help="only list the kernels one cold run of this case compiles")
    parser.add_argument("--instructions", choices=list(CASES),
                        help="only count the instructions of one cold run of this case "
                             "(valgrind's cachegrind: independent of the machine's speed)")
    args = parser.parse_args(argv)
    if args.instructions:
        count = instructions(args.instructions)
        if not args.json_only:
            print(f"{args.instructions}: {count['instructions'] / 1e9:.2f} G instructions, cold "
                  f"({count['wall_under_valgrind_s']:.0f} s under valgrind)")
        print(json.dumps(count, indent=1))
        return 0
    if args.compile_profile:
        profile = compile_profile(args.compile_profile)
        if not args.json_only:
            print(f"{args.compile_profile}: wall {profile['wall_s']:.1f} s, CPU "
                  f"{profile['cpu_s']:.1f} s, Numba compile {profile['compiled_total_s']:.1f} s "
                  f"(LLVM {profile['llvm_total_s']:.1f} s)")
            print("     self     LLVM    total  kernel: its largest passes")
            for k in profile["kernels"][:25]:
                passes = sorted(k["passes_s"].items(), key=lambda p: -p[1])[:3]
                print(f"  {k['self_s']:7.2f} {k['llvm_s']:7.2f} {k['total_s']:8.2f}  "
                      f"{k['module']}.{k['function']}: "
                      + ", ".join(f"{name} {t:.2f}" for name, t in passes))
        print(json.dumps(profile, indent=1))
        return 0
    result = b6(args.repeats, tuple(args.cases) if args.cases else None)
    if not args.json_only:
        print(table(result))
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
