"""``flexmech`` under faults: signals in each phase, a full disk, two runs into one folder.

Each case runs the real command as a subprocess. The phases are found by the test-only hook
of ``src/flexmech/_faults.py`` (``FLEXMECH_TEST_PHASES=1`` announces them on stderr,
``FLEXMECH_TEST_PAUSE=PHASE`` waits there), so no case depends on guessing how long a phase
lasts. What must hold (``src/flexmech/io/results.py``): exit 130 on SIGINT, 143 on SIGTERM, 2
on a full disk or a folder in use; one line on stderr; the output folder as it was before the
run (absent if the run would have created it); no hidden leftovers.

The cache cases of ``tests/test_environment.py`` (an emptied index, a truncated entry, a cache
path that is a file or writable by others) are not repeated here.
"""

import os
import resource
import signal
import subprocess
import sys
import time

import pytest

import flexmech

#: The package under test, first on the subprocesses' path (they run in other folders).
SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(flexmech.__file__)))
ENV = {**os.environ, "PYTHONPATH": SOURCE_ROOT}
OPEN_LOOP = ("simulate", "--duration", "0.3")
CLOSED_LOOP = ("simulate", "--controller", "noc-lqg", "--duration", "600")
EXIT = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}


def _start(*args, cwd, **env):
    return subprocess.Popen([sys.executable, "-m", "flexmech", *args], cwd=cwd,
                            env={**ENV, "FLEXMECH_TEST_PHASES": "1", **env},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(process, phase, timeout=240.0):
    """Read stderr up to the announcement of ``phase``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = process.stderr.readline()
        if line.strip() == f"flexmech-test: phase {phase}":
            return
        if not line and process.poll() is not None:
            break
    process.kill()
    raise AssertionError(f"no phase {phase}: exit {process.poll()}, {process.stderr.read()}")


def _finish(process, timeout=60.0):
    stdout, stderr = process.communicate(timeout=timeout)
    lines = [line for line in stderr.splitlines() if not line.startswith("flexmech-test:")]
    return process.returncode, stdout, lines


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A folder holding an open-loop result set (and a warm kernel cache for the cases)."""
    folder = tmp_path_factory.mktemp("previous") / "out"
    done = subprocess.run([sys.executable, "-m", "flexmech", *OPEN_LOOP, "--out", str(folder)],
                          capture_output=True, text=True, timeout=600, env=ENV)
    assert done.returncode == 0, done.stderr
    return _snapshot(folder)


def _restore(snapshot, folder):
    folder.mkdir()
    for name, data in snapshot.items():
        (folder / name).write_bytes(data)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_compiled_closed_loop_at_once(tmp_path, signum):
    """A 600 s run (minutes of wall time) ends within seconds of the signal: the compiled
    loop runs in chunks of ~0.1 s. Bound 5 s: the 0.1 s chunk plus the interpreter's exit on a
    shared, loaded 2-core machine."""
    process = _start(*CLOSED_LOOP, "--out", "out", cwd=tmp_path)
    _wait_for(process, "simulate")
    time.sleep(0.5)
    sent = time.monotonic()
    process.send_signal(signum)
    code, stdout, lines = _finish(process)
    latency = time.monotonic() - sent
    assert (code, lines) == (EXIT[signum][0],
                             [f"flexmech simulate: {EXIT[signum][1]} (nothing half-written)"])
    assert latency < 5.0, latency
    assert stdout == "" and list(tmp_path.iterdir()) == []      # the folder it made is gone


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_writing_leaves_the_previous_set(tmp_path, previous, signum):
    _restore(previous, tmp_path / "out")
    process = _start(*OPEN_LOOP, "--crank-speed", "3", "--out", "out", cwd=tmp_path,
                     FLEXMECH_TEST_PAUSE="write")
    _wait_for(process, "write")                  # the new set is staged, not renamed in
    staged = [p.name for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]
    assert len(staged) == 1 and staged[0].startswith(f".flexmech-{process.pid}-")
    process.send_signal(signum)
    code, _, lines = _finish(process)
    assert (code, len(lines)) == (EXIT[signum][0], 1), lines
    assert _snapshot(tmp_path / "out") == previous


def test_a_second_run_into_a_folder_in_use_fails_at_once(tmp_path, previous):
    _restore(previous, tmp_path / "out")
    first = _start(*OPEN_LOOP, "--out", "out", cwd=tmp_path, FLEXMECH_TEST_PAUSE="write")
    _wait_for(first, "write")
    second = subprocess.run([sys.executable, "-m", "flexmech", *OPEN_LOOP, "--out", "out"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=120, env=ENV)
    first.send_signal(signal.SIGTERM)
    assert _finish(first)[0] == 143
    assert second.returncode == 2
    assert second.stderr.splitlines() == [
        f"flexmech simulate: error: `--out` is in use by another flexmech run (pid {first.pid}) "
        "(got 'out'); wait for that run to finish, or choose another folder"]
    assert _snapshot(tmp_path / "out") == previous


def _limit_file_size():
    resource.setrlimit(resource.RLIMIT_FSIZE, (16 * 1024, resource.RLIM_INFINITY))


def test_a_file_size_limit_is_one_line_and_changes_nothing(tmp_path, previous):
    """``ulimit -f 16``: the 23 kB NetCDF file does not fit; exit 2, one error line naming the
    folder, the folders as they were. The kernels are cached by the ``previous`` run (a sound
    cache entry is kept: ``_environment._readable_index`` parses Numba's index instead of
    unpickling it), so it is the result set that hits the limit."""
    _restore(previous, tmp_path / "out")
    for folder in ("new", "out"):
        done = subprocess.run([sys.executable, "-m", "flexmech", *OPEN_LOOP, "--out", folder],
                              cwd=tmp_path, capture_output=True, text=True, timeout=300,
                              env=ENV, preexec_fn=_limit_file_size)
        assert done.returncode == 2, done.stderr
        assert done.stderr.splitlines() == [
            f"flexmech simulate: error: --out: no space left on the device or file size limit "
            f"reached while writing into {folder} (File too large); nothing was written and the "
            "folder keeps its previous results; free some space, raise the limit (ulimit -f, "
            "quota) or choose another folder"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert _snapshot(tmp_path / "out") == previous


def test_ctrl_c_while_compiling_a_cold_cache(tmp_path):
    """An empty cache: the kernels compile after the set-up (20-60 s here); Ctrl-C 3 s into
    it ends the run within 20 s (LLVM holds the interpreter for a whole function's
    optimisation, the longest ~10 s on this machine under load)."""
    process = _start(*OPEN_LOOP, "--out", "out", cwd=tmp_path,
                     NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    _wait_for(process, "setup")
    time.sleep(3.0)
    sent = time.monotonic()
    process.send_signal(signal.SIGINT)
    code, _, lines = _finish(process)
    assert (code, lines) == (130, ["flexmech simulate: interrupted (nothing half-written)"])
    assert time.monotonic() - sent < 20.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cache"]


FAILING_FINALIZER = """
import sys
import flexmech.cli

class Part:                       # an LLVM binding object left half-built by an interrupt
    def __del__(self):
        raise AttributeError("no attribute '_as_parameter_'")

def run():
    part = Part()
    del part
    return int(sys.argv[1])

flexmech.cli.main = run
flexmech.cli.command()
"""


@pytest.mark.parametrize("code", [0, 1, 130, 143])
def test_failing_finalizers_are_reported_unless_the_run_was_interrupted(code):
    """What a Ctrl-C inside Numba's compiler leaves: an object whose ``__del__`` fails. The
    executable drops that report after an interrupted or terminated run (whose one line is
    all the user should see) and prints it as Python would after any other outcome."""
    done = subprocess.run([sys.executable, "-c", FAILING_FINALIZER, str(code)],
                          capture_output=True, text=True, timeout=60, env=ENV)
    assert done.returncode == code
    reported = done.stderr.splitlines()
    if code in (130, 143):
        assert reported == []
    else:
        assert reported[0].startswith("Exception ignored in: <function Part.__del__")
        assert reported[-1] == "AttributeError: no attribute '_as_parameter_'"


SWALLOWED_INTERRUPT = """
import ctypes, sys, time
import flexmech.cli

def run():                        # as main: a KeyboardInterrupt ends the command with 130
    callback = ctypes.CFUNCTYPE(None)(lambda: (_ for _ in ()).throw(KeyboardInterrupt))
    try:
        callback()                # as LLVM calling Numba's cache hook: the exception is dropped
        for _ in range(100):
            time.sleep(0.01)      # the run goes on, where the signal marked again ends it
    except KeyboardInterrupt:
        return 130
    return 0

flexmech.cli.main = run
flexmech.cli.command()
"""


def test_a_ctrl_c_swallowed_by_a_callback_from_c_still_ends_the_run():
    """Seen with a cold cache: Ctrl-C inside LLVM's object-cache callback was printed as
    "Exception ignored on calling ctypes callback function" and the run finished (exit 0)."""
    done = subprocess.run([sys.executable, "-c", SWALLOWED_INTERRUPT], capture_output=True,
                          text=True, timeout=60, env=ENV)
    assert (done.returncode, done.stderr) == (130, "")
