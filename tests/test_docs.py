"""The documentation: every example runs, every example is shown in the docs, the equation
index is current, and ``mkdocs build --strict`` passes (no broken link, no missing snippet, no
docstring the API reference cannot parse)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""),
       "MPLBACKEND": "Agg"}


def test_there_are_examples():
    assert len(EXAMPLES) >= 4


@pytest.mark.parametrize("example", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_runs(example, tmp_path):
    # Run from an empty folder: an example must not depend on the working directory.
    result = subprocess.run([sys.executable, str(example)], cwd=tmp_path, env=ENV,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, f"{example.name} failed:\n{result.stdout}\n{result.stderr}"
    assert result.stdout.strip(), f"{example.name} printed nothing"


def test_every_example_is_shown_in_the_docs():
    included = set()
    for page in (ROOT / "docs").glob("*.md"):
        included |= set(re.findall(r'--8<-- "([^"]+)"', page.read_text()))
    assert {p.name for p in EXAMPLES} <= included


def test_docs_build_strict(tmp_path):
    mkdocs = shutil.which("mkdocs", path=str(Path(sys.executable).parent)) or shutil.which("mkdocs")
    if mkdocs is None:
        pytest.skip("mkdocs is not installed (pip install -e '.[dev]')")
    result = subprocess.run([mkdocs, "build", "--strict", "--site-dir", str(tmp_path / "site"),
                             "--config-file", str(ROOT / "mkdocs.yml")], cwd=ROOT, env=ENV,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "site" / "api" / "index.html").is_file()
    tutorial = (tmp_path / "site" / "tutorial" / "index.html").read_text()
    assert "loop_residual" in tutorial      # the example's code, included by the snippet


def test_equation_index_is_current():
    """``docs/equations.md`` is what ``docs/equation_index.py`` prints from the docstrings now
    (regenerate it with the command in its first line when a docstring cites an equation)."""
    result = subprocess.run([sys.executable, str(ROOT / "docs" / "equation_index.py")], cwd=ROOT,
                            env=ENV, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout == (ROOT / "docs" / "equations.md").read_text(), (
        "docs/equations.md is stale: python docs/equation_index.py > docs/equations.md")
