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
