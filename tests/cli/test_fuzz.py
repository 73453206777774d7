"""Property test of the command line under hostile input (Hypothesis, derandomized).

Config files built from strategies (every field of a preset with values of the wrong type,
magnitude or nesting; unknown keys holding secret-looking values; random bytes and other
encodings) and argument lists (the known flags with hostile values, conflicting combinations)
run through :func:`flexmech.cli.main` in this process, with cheap commands: ``design``,
``beam``, ``fourbar describe``, ``sampling`` and ``simulate --backend plain`` with a run of at
most 0.01 s. Each must end with exit code 0 or 2 (never an internal error or an exception); on
2 with exactly one stderr line naming a field or an option, without a traceback, without the
value of an unknown key, and with nothing written into the ``--out`` folder.

Reproducible and bounded: ``derandomize=True`` and a fixed ``max_examples`` (the same inputs on
every run), no example database, a time bound per input (150 config files and 250 argument
lists: 16 s measured on a 2-core machine at a load average of 6).
"""

from __future__ import annotations

import os
import re
import tempfile
import time
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexmech.cli import main
from flexmech.io.config import model_schema

SECRET = "SECRET-7f3a9c"

#: Every input must be answered within this many seconds (the slowest valid one, a plain
#: 0.01 s four-bar run, takes ~0.4 s; the margin is for a loaded 2-core machine). Checked by
#: the test itself rather than Hypothesis' deadline, which reports a slow first call (imports)
#: followed by a fast replay as a flaky test.
TIME_BOUND_S = 20.0

FUZZ = settings(derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much,
                                       HealthCheck.function_scoped_fixture])

#: Count-like fields: hostile values only, or small valid ones (a valid 150-node design is
#: legitimate but takes seconds; the limits themselves are tested in test_bad_input.py).
COUNTS = ("nodes", "modes", "schedule_points", "operator_points", "substeps",
          "samples_per_second", "encoder_counts", "elements", "pid_filter_order")

hostile_float = st.sampled_from([0.0, -0.0, -1.0, 1e-300, -1e-9, 5e-324, 1e300, 1e308, -1e308,
                                 1e15, 1e-15, 2.5, 0.5])
hostile_int = st.sampled_from([-1, 0, 1, 2, 3, 5, 7, 10**4, 10**7, 10**30, -(10**30)])
hostile_text = st.sampled_from(["", "FOO", "nan", "inf", "spline", "modes", "euler", "\u00e9",
                                "a" * 300, "../../etc/passwd", "rk4", "$(reboot)", "\x1b[31m"])
scalar = st.one_of(hostile_float, hostile_int, hostile_text, st.booleans())
value = st.recursive(scalar, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(["a", "b", "length"]), inner,
                                                 max_size=2)), max_leaves=6)
identifier = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=12)


def schema_paths(kind: str) -> list[str]:
    return sorted(model_schema(kind))


SCHEMAS = {kind: schema_paths(kind) for kind in ("rotating-beam", "fourbar")}


def _set(tree: dict, path: str, item) -> None:
    keys = path.split(".")
    node = tree
    for key in keys[:-1]:
        child = node.get(key)
        if not isinstance(child, dict):
            child = node[key] = {}
        node = child
    node[keys[-1]] = item


@st.composite
def config_text(draw, kind: str) -> bytes:
    """A config file: TOML from strategies, or bytes that are not TOML (or not UTF-8)."""
    form = draw(st.sampled_from(["fields", "fields", "fields", "bytes", "encoding", "deep"]))
    if form == "bytes":
        return draw(st.binary(max_size=200))
    if form == "deep":
        depth = draw(st.integers(10, 3000))
        opener, closer = draw(st.sampled_from([("[", "]"), ("{a=", "}")]))
        return ("x = " + opener * depth + ("1" if opener != "[" else "") + closer * depth).encode()
    tree: dict = {}
    if draw(st.booleans()):
        tree["preset"] = draw(st.one_of(
            st.sampled_from(["cho1995-rotating-beam", "cho1995-fourbar", "nope"]), scalar))
    for _ in range(draw(st.integers(0, 4))):
        path = draw(st.sampled_from(SCHEMAS[kind]))
        leaf = path.rsplit(".", 1)[-1]
        item = draw(st.one_of(hostile_int, st.integers(3, 7)) if leaf in COUNTS else value)
        _set(tree, path, item)
    for _ in range(draw(st.integers(0, 2))):           # unknown keys with secret-looking values
        _set(tree, draw(st.sampled_from(["", "beam.", "simulation.", "x.y."])) +
             draw(identifier) + "_token", SECRET)
    text = tomli_w.dumps(tree)
    if form == "encoding":
        return text.encode(draw(st.sampled_from(["utf-16", "utf-32", "latin-1", "utf-8"]))) \
            + draw(st.sampled_from([b"", "caf\u00e9 = 1\n".encode("latin-1")]))
    return text.encode()


#: Tokens for option values: numbers of every kind, words, flags, empty.
token = st.sampled_from(["-1", "0", "1", "3", "7", "1e-300", "1e308", "-1e-3", "nan", "inf",
                         "-inf", "abc", "", "10000", "1e9", "2.5", "spline", "modes", "euler",
                         "shift", "noc-lqg", "pid", "--json", "\u00e9"])
override = st.one_of(
    st.builds(lambda path, item: f"{path}={item}",
              st.sampled_from(SCHEMAS["rotating-beam"] + SCHEMAS["fourbar"]),
              st.sampled_from(["-1", "0", "1e308", "nan", '"FOO"', "[1, 2]", '["a"]', "{a = 1}",
                               "true", "[[[]]]", "[" * 2000, "1e-300"])),
    st.sampled_from([f'beam.api_token="{SECRET}"', f"password={SECRET}",
                     f'simulation.x.key = "{SECRET}"']))      # unknown keys, secret values

COMMAND_FLAGS = {
    ("beam",): ["--nodes", "--modes", "--length", "--mass-per-length", "--flexural-rigidity",
                "--bc", "--method"],
    ("design",): ["--nodes", "--modes", "--discretization", "--q-position", "--q-velocity", "--r",
                  "--operator", "--sample-time", "--preset", "--set"],
    ("fourbar", "describe"): ["--preset", "--set"],
    ("sampling",): ["--q-position", "--q-velocity", "--r", "--target", "--set"],
    ("simulate", "--backend", "plain"): ["--crank-speed", "--spin-up-time", "--nodes",
                                         "--controller", "--sample-time", "--seed", "--drive",
                                         "--integrator", "--substeps", "--reference", "--set",
                                         "--plant", "--predictor"],
}

#: ``simulate`` runs at most 0.01 s; any other --duration given is one that must be refused.
SIM_DURATIONS = ["0.01", "0", "-1", "nan", "1e9", "abc", "1e-300"]


@st.composite
def arguments(draw) -> list[str]:
    command = draw(st.sampled_from(sorted(COMMAND_FLAGS)))
    argv = list(command)
    for flag in draw(st.lists(st.sampled_from(COMMAND_FLAGS[command]), max_size=4)):
        argv += [flag, draw(override if flag == "--set" else token)]
    if command[0] == "simulate":
        duration = draw(st.sampled_from(SIM_DURATIONS))
        if "--controller" in argv and duration == "0.01":
            duration = "-1"          # a valid closed loop would compile its kernels: seconds
        argv += ["--duration", duration]
    return argv


def check_outcome(argv: list[str], capsys, out: Path | None = None) -> None:
    start = time.perf_counter()
    try:
        code = main(argv)
    except SystemExit as exc:        # argparse's usage errors
        code = exc.code
    elapsed = time.perf_counter() - start
    captured = capsys.readouterr()
    assert elapsed < TIME_BOUND_S, (argv, elapsed)
    err = captured.err
    assert code in (0, 2), (argv, code, err)
    assert "Traceback" not in err and "internal error" not in err, (argv, err)
    assert SECRET not in err and SECRET not in captured.out, (argv, err)
    if code == 2:
        lines = [line for line in err.splitlines() if not line.startswith("note:")]
        assert len(lines) == 1, (argv, err)
        assert re.search(r"`[^`]+`|argument -|argument [A-Z]|invalid choice|required", err), \
            (argv, err)
        if out is not None:
            assert not out.exists() or not any(out.iterdir()), (argv, list(out.iterdir()))


COUNT = {"configs": 0, "arguments": 0}


@settings(FUZZ, max_examples=150)
@given(kind_command=st.sampled_from([("rotating-beam", ["design"]),
                                     ("rotating-beam", ["sampling"]),
                                     ("fourbar", ["fourbar", "describe"]),
                                     ("fourbar", ["simulate", "--backend", "plain",
                                                  "--duration", "0.01"])]),
       data=st.data())
def test_hostile_config_files(kind_command, data, capsys):
    kind, command = kind_command
    content = data.draw(config_text(kind))
    COUNT["configs"] += 1
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "config.toml"
        path.write_bytes(content)
        out = Path(folder) / "out"
        extra = ["--out", str(out)] if command[0] == "simulate" else []
        check_outcome([*command, "--config", str(path), *extra], capsys,
                      out if extra else None)


@settings(FUZZ, max_examples=250)
@given(argv=arguments())
def test_hostile_arguments(argv, capsys):
    COUNT["arguments"] += 1
    if argv[0] == "simulate":
        with tempfile.TemporaryDirectory() as folder:
            out = Path(folder) / "out"
            check_outcome([*argv, "--out", str(out)], capsys, out)
    else:
        check_outcome(argv, capsys)


@pytest.fixture(autouse=True, scope="module")
def _report_counts():
    yield
    if os.environ.get("FLEXMECH_FUZZ_REPORT"):
        print(f"\nfuzz inputs tried: {COUNT}")
