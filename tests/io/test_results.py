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
    """Every HDF5 object's dtype, shape and attributes, object references and the library
    versions left out."""
    import h5py

    skip = {"DIMENSION_LIST", "REFERENCE_LIST", "_NCProperties"}
    layout = {}
    with h5py.File(path) as f:
        def visit(name, obj):
            attrs = {k: repr(np.asarray(v).tolist()) for k, v in obj.attrs.items()  # nan == nan
                     if k not in skip}
            layout[name] = (str(obj.dtype), obj.shape, obj.chunks, obj.compression, attrs)
        f.visititems(visit)
        layout["/"] = {k: repr(v) for k, v in f.attrs.items() if k not in skip}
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
                 "count": ("time", np.arange(7))}
    coords = {"time": ("time", t, {"units": "s"}),
              "coupler_node": ("coupler_node", np.arange(4))}
    attrs = {"title": "test", "preset": "cho1995-fourbar"}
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
    assert list(tmp_path.iterdir()) == []
