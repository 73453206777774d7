"""Atomic result files: complete or absent, with ordinary permissions."""

import os

import numpy as np
import pytest

from flexmech.io.results import atomic_path, write_csv, write_json


def test_written_files_have_umask_permissions(tmp_path):
    umask = os.umask(0o022)
    try:
        path = write_json(tmp_path / "a.json", {"x": np.float64(1.5), "y": np.arange(2)})
    finally:
        os.umask(umask)
    assert (path.stat().st_mode & 0o777) == 0o644
    assert path.read_text().startswith("{")


def test_failure_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), atomic_path(tmp_path / "b.txt") as tmp:
        tmp.write_text("half")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="CSV columns differ in length"):
        write_csv(tmp_path / "c.csv", {"a": [1, 2], "b": [1]})
    assert list(tmp_path.iterdir()) == []


def _h5_layout(path):
    """Every HDF5 object in creation order: its dtype, shape, chunks, compression, fill value,
    attributes and dimension scales (the objects its references point to, by name), the
    library versions left out."""
    import h5py

    skip = {"DIMENSION_LIST", "REFERENCE_LIST", "_NCProperties"}
    layout = []
    with h5py.File(path) as f:
        def visit(name, obj):
            attrs = {k: repr(np.asarray(v).tolist()) for k, v in obj.attrs.items()  # nan == nan
                     if k not in skip}
            scales = [[f[ref].name for ref in axis] for axis in obj.attrs.get("DIMENSION_LIST", [])]
            users = sorted((f[ref].name, int(axis)) for ref, axis
                           in obj.attrs.get("REFERENCE_LIST", []))
            layout.append((name, str(obj.dtype), obj.shape, obj.chunks, obj.compression,
                           repr(obj.fillvalue), attrs, scales, users,
                           obj.id.get_create_plist().get_attr_creation_order()))
        f.visititems(visit)
        layout.append(("/", {k: repr(v) for k, v in f.attrs.items() if k not in skip},
                       f.id.get_create_plist().get_link_creation_order(),
                       h5py.check_string_dtype(f.attrs.get_id("_NCProperties").dtype)))
    return layout


def test_netcdf_is_what_xarray_writes(tmp_path):
    """Reference: xarray's own writer (``Dataset.to_netcdf(engine="h5netcdf")``) on the same
    variables; the file read back by xarray, its encodings and its HDF5 layout agree."""
    xr = pytest.importorskip("xarray")
    from flexmech.io.results import write_netcdf

    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 1.0, 7)
    variables = {"theta2": ("time", rng.standard_normal(7), {"units": "rad"}),
                 "coupler_curvature": (("time", "coupler_node"), rng.standard_normal((7, 4)),
                                       {"units": "1/m", "long_name": "coupler nodal curvature"}),
                 "count": ("time", np.arange(7)),
                 "mode_shape": (("mode", "time"), rng.standard_normal((2, 7)),
                                {"mode_count": 2, "scale": 0.5})}
    coords = {"time": ("time", t, {"units": "s"}),
              "coupler_node": ("coupler_node", np.arange(4))}
    attrs = {"title": "test", "preset": "cho1995-fourbar", "sample_time": 0.005, "seed": 3}
    ours = write_netcdf(tmp_path / "ours.nc", variables, coords, attrs)
    xr.Dataset(variables, coords=coords, attrs=attrs).to_netcdf(tmp_path / "xr.nc",
                                                                engine="h5netcdf")
    with xr.open_dataset(ours, engine="h5netcdf") as a, \
            xr.open_dataset(tmp_path / "xr.nc", engine="h5netcdf") as b:
        xr.testing.assert_identical(a.load(), b.load())
        assert list(a.variables) == list(b.variables)
        for name in b.variables:
            assert ({k: repr(v) for k, v in a[name].encoding.items() if k != "source"}
                    == {k: repr(v) for k, v in b[name].encoding.items() if k != "source"})
    assert _h5_layout(ours) == _h5_layout(tmp_path / "xr.nc")


def test_netcdf_bad_variables_write_nothing(tmp_path):
    from flexmech.io.results import write_netcdf

    with pytest.raises(ValueError, match="dimension 'time' has size 3, another variable gives it 2"):
        write_netcdf(tmp_path / "a.nc", {"a": ("time", np.zeros(2)), "b": ("time", np.zeros(3))})
    with pytest.raises(ValueError, match="2-d values for dimensions"):
        write_netcdf(tmp_path / "a.nc", {"a": ("time", np.zeros((2, 2)))})
    with pytest.raises(ValueError, match="must be integer or floating point, got dtype bool"):
        write_netcdf(tmp_path / "a.nc", {"a": ("time", np.zeros(2, dtype=bool))})
    with pytest.raises(ValueError, match="'label': must be a dimension coordinate"):
        write_netcdf(tmp_path / "a.nc", {"a": ("time", np.zeros(2))},
                     {"label": ("time", np.arange(2))})
    with pytest.raises(ValueError, match="'time': named like a dimension but not its coordinate"):
        write_netcdf(tmp_path / "a.nc", {"a": ("time", np.zeros(2)),
                                         "time": (("time", "mode"), np.zeros((2, 2)))})
    with pytest.raises(ValueError, match="attribute 'closed' of the file: must be a string"):
        write_netcdf(tmp_path / "a.nc", {"a": ("time", np.zeros(2))}, attrs={"closed": True})
    with pytest.raises(ValueError, match="attribute 'rows' of variable 'a'"):
        write_netcdf(tmp_path / "a.nc", {"a": ("time", np.zeros(2), {"rows": np.eye(2)})})
    assert list(tmp_path.iterdir()) == []


# -- result sets (io/results.py module notes) ---------------------------------------------------

NAMES = ["a.nc", "b.csv"]


def _write_set(folder, text, names=NAMES, fail_after=None):
    with folder.result_set(names) as staged:
        for i, name in enumerate(names):
            if i == fail_after:
                raise RuntimeError("boom")
            (staged / name).write_text(f"{text} {name}")


def _hidden(path):
    return sorted(p.name for p in path.iterdir() if p.name.startswith("."))


def test_a_result_set_appears_whole_or_not_at_all(tmp_path):
    from flexmech.io.results import output_folder

    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="boom"), output_folder(out) as folder:
        _write_set(folder, "new", fail_after=1)
    assert not out.exists()                      # created by the run, removed with it
    with output_folder(out) as folder:
        _write_set(folder, "old")
    with pytest.raises(RuntimeError, match="boom"), output_folder(out) as folder:
        _write_set(folder, "new", fail_after=1)
    assert {p.name: p.read_text() for p in out.iterdir()} == {n: f"old {n}" for n in NAMES}
    with output_folder(out) as folder:
        _write_set(folder, "new")
    assert {p.name: p.read_text() for p in out.iterdir()} == {n: f"new {n}" for n in NAMES}


def test_a_result_set_keeps_modes_and_replaces_links_not_their_targets(tmp_path):
    from flexmech.io.results import output_folder

    out = tmp_path / "out"
    out.mkdir()
    (out / "a.nc").write_text("old")
    os.chmod(out / "a.nc", 0o640)
    (tmp_path / "target.csv").write_text("target")
    os.symlink(tmp_path / "target.csv", out / "b.csv")
    umask = os.umask(0o022)
    try:
        with output_folder(out) as folder:
            _write_set(folder, "new", names=NAMES + ["c.json"])
    finally:
        os.umask(umask)
    assert (out / "a.nc").stat().st_mode & 0o777 == 0o640
    assert (out / "c.json").stat().st_mode & 0o777 == 0o644
    assert not (out / "b.csv").is_symlink() and (out / "b.csv").read_text() == "new b.csv"
    assert (tmp_path / "target.csv").read_text() == "target"
    assert _hidden(out) == []


def test_a_second_run_into_a_held_folder_fails_at_once(tmp_path):
    from flexmech.errors import ConfigError
    from flexmech.io.results import output_folder

    with output_folder(tmp_path) as first:
        with pytest.raises(ConfigError, match=rf"`--out` is in use by another flexmech run "
                           rf"\(pid {os.getpid()}\).*wait for that run to finish"):
            with output_folder(tmp_path):
                pass
        _write_set(first, "first")                  # the holder is not disturbed
    with output_folder(tmp_path) as again:          # released when the first run ended
        _write_set(again, "again")
    assert (tmp_path / "a.nc").read_text() == "again a.nc"


def test_what_a_killed_run_left_is_completed_or_removed_by_the_next(tmp_path):
    """A staging folder marked COMMIT (killed among its renames) is renamed into place; an
    unmarked one (killed while writing) and single-file temporaries are removed; entries newer
    than the lock (not ours to judge) and other hidden files are left alone."""
    from flexmech.io.results import COMMIT, output_folder

    (tmp_path / "a.nc").write_text("old a.nc")
    killed = tmp_path / ".flexmech-4242-x1y2z3.tmp"
    (killed / "set-1").mkdir(parents=True)
    (killed / "set-1" / "b.csv").write_text("new b.csv")       # a.nc was renamed already
    (killed / "set-1" / COMMIT).write_text("")
    (killed / "set-2").mkdir()
    (killed / "set-2" / "c.json").write_text("half")           # never committed
    (tmp_path / ".b.csv.k3j_9q0z.tmp").write_text("half")
    (tmp_path / ".profile").write_text("user's")
    old = 1_000_000_000
    for path in (killed, tmp_path / ".b.csv.k3j_9q0z.tmp"):
        os.utime(path, (old, old))
    with output_folder(tmp_path):
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == [".profile", "a.nc", "b.csv"]
    assert (tmp_path / "b.csv").read_text() == "new b.csv"


def test_signals_wait_until_the_set_is_renamed_in(tmp_path, monkeypatch):
    """Ctrl-C between two renames is held back until the last one: the set stays whole."""
    import signal

    from flexmech.io import results

    rename = os.replace
    calls = []

    def replace_and_interrupt(src, dst):
        rename(src, dst)
        calls.append(dst)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(results.os, "replace", replace_and_interrupt)
    with pytest.raises(KeyboardInterrupt), results.output_folder(tmp_path) as folder:
        _write_set(folder, "new")
    assert len(calls) == 2
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == {n: f"new {n}" for n in NAMES}


def test_a_full_disk_is_one_message_and_leaves_the_previous_set(tmp_path):
    import resource

    from flexmech.errors import OutputError
    from flexmech.io.results import output_folder

    with output_folder(tmp_path) as folder:
        _write_set(folder, "old")
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (4096, hard))   # SIGXFSZ is ignored by Python
    try:
        with pytest.raises(OutputError, match=r"^--out: no space left on the device or file "
                           r"size limit reached while writing into .* \(File too large\); "
                           r"nothing was written"), output_folder(tmp_path) as folder:
            with folder.result_set(NAMES) as staged:
                write_csv(staged / "a.nc", {"x": np.arange(10_000.0)})
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == {n: f"old {n}" for n in NAMES}
