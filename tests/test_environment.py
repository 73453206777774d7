"""What flexmech does to the process that imports it (nothing), and where it caches its compiled
kernels (src/flexmech/_environment.py): private folders only, one per version of the sources,
unreadable entries discarded. Every case runs fresh interpreters with a private home and cache;
the reference for "untouched" is the same script run without flexmech."""

import glob
import json
import os
import pickle
import shutil
import subprocess
import sys

import pytest

import flexmech

#: The folder holding the flexmech package under test (put first on the subprocesses' path).
SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(flexmech.__file__)))

#: A kernel in a file of its own (Numba caches only functions defined in files); prints its
#: result and how many of its compiled versions came from the cache.
PROBE = """
from flexmech._kernels import kernel

@kernel
def halve(x):
    return x / 2.0

print(halve(3.0), sum(halve.stats.cache_hits.values()))
"""


def _environment(tmp_path, **values) -> dict:
    """A clean environment: home in ``tmp_path``, no Numba or XDG cache setting, the package
    under test first on the path; ``values`` added."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("NUMBA_", "XDG_", "OPENBLAS_", "MKL_", "OMP_", "MPLBACKEND"))}
    home = tmp_path / "home"
    home.mkdir(exist_ok=True)
    env.update(HOME=str(home), PYTHONPATH=SOURCE_ROOT, TMPDIR=str(tmp_path))
    env.update(values)
    return env


def _run(env, script: str, folder, *args) -> subprocess.CompletedProcess:
    """Run ``script`` as a file in ``folder`` (created) with ``env``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "script.py"
    path.write_text(script)
    return subprocess.run([sys.executable, str(path), *map(str, args)], env=env, cwd=folder,
                          capture_output=True, text=True)


def _probe(env, folder):
    out = _run(env, PROBE, folder)
    assert out.returncode == 0, out.stderr
    return out


def _indexes(folder) -> list[str]:
    return sorted(glob.glob(os.path.join(str(folder), "**", "*.nbi"), recursive=True))


# -- importing flexmech changes nothing -------------------------------------------------------

STATE = """
import json, os, sys
import matplotlib, numba, numpy
from numba import njit

if sys.argv[1] == "flexmech":
    import flexmech
    import flexmech.control.compiled_noc_lqg          # defines kernels
    from flexmech._kernels import kernel
    from flexmech.studies.plots import figure

    @kernel
    def twice(x):
        return 2.0 * x

    assert twice(1.5) == 3.0
    fig, ax = figure()
    ax.plot([0, 1])
    fig.savefig(os.devnull, format="png")

import scipy.linalg, threadpoolctl


@njit(cache=True)
def ratio(a, b):
    return a / b


try:
    ratio(1.0, 0.0)
    division = "no error"
except ZeroDivisionError:
    division = "ZeroDivisionError"
ratio_indexes = sorted(os.path.relpath(os.path.join(where, name), sys.argv[2])
                       for where, _, files in os.walk(sys.argv[2]) for name in files
                       if name.startswith("script.ratio") and name.endswith(".nbi"))
print(json.dumps({
    "environ": {k: v for k, v in os.environ.items() if k != "PWD"},
    "backend": matplotlib.get_backend(),
    "pyplot": "matplotlib.pyplot" in sys.modules,
    "blas_threads": sorted((i["filepath"], i["num_threads"]) for i in threadpoolctl.threadpool_info()),
    "numba_config": {k: repr(v) for k, v in vars(numba.config).items() if k.isupper()},
    "user_division": division,
    "user_cache": ratio_indexes,
}))
"""


def test_importing_and_using_flexmech_leaves_the_process_as_it_was(tmp_path):
    # Reference: the same script without flexmech, in an identical fresh folder. MPLBACKEND
    # names a backend other than the one flexmech draws with.
    states = {}
    for case in ("plain", "flexmech"):
        root = tmp_path / case
        root.mkdir()
        env = _environment(root, MPLBACKEND="svg")
        out = _run(env, STATE, root / "work", case, root)
        assert out.returncode == 0, out.stderr
        states[case] = json.loads(out.stdout)
    plain, used = states["plain"], states["flexmech"]
    for env in (plain, used):         # the folders differ by name only
        env["environ"] = {k: v.replace(str(tmp_path / "flexmech"), str(tmp_path / "plain"))
                          for k, v in env["environ"].items()}
    assert used["environ"] == plain["environ"]
    assert used["backend"] == plain["backend"] == "svg" and not used["pyplot"]
    assert used["blas_threads"] == plain["blas_threads"]
    assert used["numba_config"] == plain["numba_config"]
    assert used["user_division"] == plain["user_division"] == "ZeroDivisionError"
    assert used["user_cache"] == plain["user_cache"] != []        # where Numba puts it


def test_the_command_limits_blas_threads_only_while_it_works():
    script = ("import threadpoolctl, scipy.linalg\n"
              "from flexmech._environment import command_settings\n"
              "info = lambda: sorted(i['num_threads'] for i in threadpoolctl.threadpool_info()"
              " if i['user_api'] == 'blas')\n"
              "before = info()\n"
              "with command_settings():\n"
              "    inside = info()\n"
              "print(before == info(), set(inside))\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=dict(os.environ, PYTHONPATH=SOURCE_ROOT))
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "{1}"]


# -- the cache folder ------------------------------------------------------------------------

def test_source_stamp_follows_module_content_not_bytecode_or_dates(tmp_path):
    from flexmech._environment import source_stamp

    (tmp_path / "sub").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "sub" / "b.py").write_text("y = 2\n")
    first = source_stamp(str(tmp_path))
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "__pycache__" / "c.py").write_text("cached = True\n")   # pruned folder
    (tmp_path / "notes.txt").write_text("not a module")
    os.utime(tmp_path / "a.py", (1e9, 1e9))                               # a checkout
    assert source_stamp(str(tmp_path)) == first
    (tmp_path / "sub" / "b.py").write_text("y = 20\n")                  # an edit elsewhere
    assert source_stamp(str(tmp_path)) != first


def test_kernels_are_cached_in_private_folders_under_the_home_cache(tmp_path):
    env = _environment(tmp_path, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    assert _probe(env, tmp_path / "scripts").stdout.split() == ["1.5", "0"]
    assert _probe(env, tmp_path / "scripts").stdout.split() == ["1.5", "1"]     # from the cache
    (stamp,) = os.listdir(tmp_path / "xdg" / "flexmech" / "numba")
    for folder in ("flexmech", "flexmech/numba", f"flexmech/numba/{stamp}"):
        assert os.stat(tmp_path / "xdg" / folder).st_mode & 0o777 == 0o700
    assert _indexes(tmp_path / "xdg") and not _indexes(tmp_path / "scripts")


def test_a_relative_xdg_cache_home_is_ignored(tmp_path):
    env = _environment(tmp_path, XDG_CACHE_HOME="relative/cache")
    _probe(env, tmp_path / "scripts")
    assert not (tmp_path / "scripts" / "relative").exists()
    assert _indexes(tmp_path / "home" / ".cache" / "flexmech")


def _unwritable_home(tmp_path) -> dict:
    """An environment whose home cache cannot be made (home is a file): the fallback in the
    temporary folder ``tmp_path`` is used."""
    (tmp_path / "home-file").write_text("")
    return _environment(tmp_path, HOME=str(tmp_path / "home-file"))


def test_a_fallback_folder_others_can_write_is_refused(tmp_path):
    # Cache poisoning: another local user made the fallback folder first (mode 0777) to plant
    # a cache index that Numba would unpickle.
    env = _unwritable_home(tmp_path)
    planted = tmp_path / f"flexmech-{os.getuid()}"
    planted.mkdir()
    planted.chmod(0o777)
    out = _probe(env, tmp_path / "scripts")
    assert out.stdout.split() == ["1.5", "0"]
    assert out.stderr.count("can be written by other users") == 1
    assert not _indexes(planted) and not _indexes(tmp_path / "scripts")


@pytest.mark.skipif(not hasattr(os, "getuid") or os.getuid() != 0,
                    reason="giving a folder to another user needs root")
def test_a_fallback_folder_owned_by_another_user_is_refused(tmp_path):
    env = _unwritable_home(tmp_path)
    planted = tmp_path / f"flexmech-{os.getuid()}"
    planted.mkdir(mode=0o700)
    os.chown(planted, 65534, 65534)
    out = _probe(env, tmp_path / "scripts")
    assert out.stdout.split() == ["1.5", "0"]
    assert out.stderr.count("belongs to user id 65534") == 1
    assert not _indexes(planted) and not _indexes(tmp_path / "scripts")


def test_the_fallback_folder_is_private_when_flexmech_makes_it(tmp_path):
    env = _unwritable_home(tmp_path)
    assert _probe(env, tmp_path / "scripts").stdout.split() == ["1.5", "0"]
    assert _probe(env, tmp_path / "scripts").stdout.split() == ["1.5", "1"]
    assert os.stat(tmp_path / f"flexmech-{os.getuid()}").st_mode & 0o777 == 0o700


@pytest.mark.parametrize("damage", ["empty index", "truncated data"])
def test_an_unreadable_cache_entry_is_discarded_and_compiled_again(tmp_path, damage):
    env = _environment(tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    _probe(env, tmp_path / "scripts")
    (index,) = _indexes(tmp_path / "cache")
    if damage == "empty index":
        open(index, "w").close()
    else:
        (data,) = glob.glob(index[:-len(".nbi")] + ".*.nbc")
        with open(data, "r+b") as f:
            f.truncate(os.path.getsize(data) // 2)
    out = _probe(env, tmp_path / "scripts")
    assert out.stdout.split() == ["1.5", "0"]                        # compiled again
    assert out.stderr.count("discarded 1 unreadable") == 1
    again = _probe(env, tmp_path / "scripts")
    assert again.stdout.split() == ["1.5", "1"] and "discarded" not in again.stderr


def test_a_user_numba_cache_dir_gets_a_folder_per_version_of_the_sources(tmp_path):
    # Stale kernels: a kernel's cached machine code holds the kernels it calls from other
    # files, and Numba checks only the kernel's own file. An edit of the callee's file must
    # reach the cached caller.
    package = tmp_path / "pkg" / "flexmech"
    shutil.copytree(os.path.dirname(os.path.abspath(flexmech.__file__)), package,
                    ignore=shutil.ignore_patterns("__pycache__"))
    callee = package / "_probe_callee.py"
    callee.write_text("from flexmech._kernels import kernel\n\n\n"
                      "@kernel(no_cpython_wrapper=True)\ndef value():\n    return 1.0\n")
    (package / "_probe_caller.py").write_text(
        "from flexmech._kernels import kernel\nfrom flexmech._probe_callee import value\n\n\n"
        "@kernel\ndef caller():\n    return value()\n")
    script = "from flexmech._probe_caller import caller\nprint(caller())\n"
    env = _environment(tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
                       PYTHONPATH=str(tmp_path / "pkg"))
    first = _run(env, script, tmp_path / "scripts")
    assert first.returncode == 0 and first.stdout.split() == ["1.0"], first.stderr
    callee.write_text(callee.read_text().replace("return 1.0", "return 2.0"))
    edited = _run(env, script, tmp_path / "scripts")
    assert edited.returncode == 0 and edited.stdout.split() == ["2.0"], edited.stderr
    assert len(os.listdir(tmp_path / "cache" / "flexmech")) == 2          # one per version


def test_a_numba_cache_dir_that_is_a_file_is_not_used(tmp_path):
    # Numba would cache inside the package (or next to the script) instead.
    (tmp_path / "cache-file").write_text("")
    env = _environment(tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "cache-file"))
    out = _probe(env, tmp_path / "scripts")
    assert out.stdout.split() == ["1.5", "0"]
    assert out.stderr.count("is not a folder") == 1
    assert not _indexes(tmp_path / "scripts") and not _indexes(SOURCE_ROOT)
    assert _indexes(tmp_path / "home" / ".cache" / "flexmech")


def test_an_index_naming_types_of_an_unimported_module_is_readable(tmp_path):
    """Numba's index keys name flexmech's own types (e.g. the spin-up drive's named tuple).
    Unpickling them would import their module while the cache folder is being chosen; the
    check parses the index instead, so a sound entry is kept (it used to be discarded and its
    kernel compiled again in every process)."""
    import numba

    from flexmech._environment import _readable_index

    index = tmp_path / "k.nbi"
    (tmp_path / "f.1.nbc").write_bytes(pickle.dumps("data"))
    overloads = b"(S'stamp'\n(dcno_such_module_flexmech\nThing\nS'f.1.nbc'\nst."
    with pytest.raises(ModuleNotFoundError):
        pickle.loads(overloads)
    index.write_bytes(pickle.dumps(numba.__version__) + overloads)
    assert _readable_index(str(index), numba.__version__)
    index.write_bytes(pickle.dumps(numba.__version__) + overloads[:-3])   # truncated
    assert not _readable_index(str(index), numba.__version__)
