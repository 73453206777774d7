"""`flexmech.io.cache`: a stored NOC-LQG design is the computed one field by
field and bit by bit (the reference: `design_noc_lqg` run again), a changed input misses the
cache, and inputs or files the cache cannot trust fall back to designing."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from flexmech.control.digital import SamplingWarning
from flexmech.control.noc_lqg import NocLqgController, NocLqgOptions, design_noc_lqg
from flexmech.experiments.fourbar_loop import curvature_row
from flexmech.io import cache
from flexmech.io.config import load_config
from flexmech.mechanisms.fourbar.dynamics import FourBarModel
from flexmech.mechanisms.fourbar.geometry import from_config
from flexmech.simulation.trajectories import CrankSpeedReference

OPTIONS = NocLqgOptions(schedule_points=4, reference_deflection="quasi-static")


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setattr(cache, "kernel_cache_dir", lambda: str(tmp_path))
    return tmp_path


@pytest.fixture(scope="module")
def problem():
    config = load_config(preset="cho1995-fourbar", overrides=["coupler.nodes=3", "rocker.nodes=3"])
    model = FourBarModel(from_config(config))
    n = 2 * model.num_dof
    C = np.array([np.eye(n)[0], curvature_row(model, "coupler", 1)])
    return model, CrankSpeedReference(2.4166), C, np.array([2 * math.pi / 4096 / 12 ** 0.5, 2e-4])


def _cached(problem, counter, sample_time=0.005, options=OPTIONS, reference=None):
    model, ref, C, std = problem
    ref = reference or ref

    def design():
        counter.append(1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SamplingWarning)
            return design_noc_lqg(model, ref, C, std, sample_time=sample_time, options=options,
                                  input_limit=5.0)

    return cache.cached_design(
        design, NocLqgController, kept={"model": model, "reference": ref, "options": options},
        inputs={"C": C, "measurement_std": std, "sample_time": sample_time, "input_limit": 5.0})


def _same(a: NocLqgController, b: NocLqgController) -> None:
    for f in dataclasses.fields(NocLqgController):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            assert np.array_equal(x, y) and np.asarray(x).dtype == np.asarray(y).dtype, f.name
        else:
            assert x is y or x == y, f.name


def test_a_stored_design_is_the_computed_one(folder, problem):
    calls = []
    first = _cached(problem, calls)
    second = _cached(problem, calls)
    assert len(calls) == 1 and len(list((folder / "designs").glob("*.npz"))) == 1
    _same(first, second)
    assert second.model is problem[0] and second.deflection_table is not None
    # the step of the loaded controller is the computed one's
    x = np.zeros(2 * problem[0].num_dof)
    x[problem[0].num_dof] = 2.4166
    y = problem[2] @ x
    for t in (0.0, 0.37):
        u1, x1, _ = first.step(t, y, x)
        u2, x2, _ = second.step(t, y, x)
        assert np.array_equal(u1, u2) and np.array_equal(x1, x2)


def test_a_changed_input_designs_again(folder, problem):
    calls = []
    _cached(problem, calls)
    _cached(problem, calls, sample_time=0.004)
    _cached(problem, calls, options=dataclasses.replace(OPTIONS, max_torque=3.0))
    _cached(problem, calls, reference=CrankSpeedReference(2.0))
    assert len(calls) == 4
    _cached(problem, calls, sample_time=0.004)
    assert len(calls) == 4


def test_an_input_the_key_cannot_describe_is_not_cached(folder, problem):
    calls = []
    model, _, C, std = problem

    class Reference:                      # neither a dataclass nor slots: no exact key
        speed = 2.4166

        def __call__(self, t):
            return 2.4166 * t, 2.4166, 0.0

    assert cache.cache_key(reference=Reference()) is None
    for _ in range(2):
        _cached(problem, calls, reference=Reference())
    assert len(calls) == 2 and not (folder / "designs").exists()


def test_an_unreadable_file_is_designed_again_and_replaced(folder, problem):
    calls = []
    _cached(problem, calls)
    [stored] = (folder / "designs").glob("*.npz")
    stored.write_bytes(b"not a design")
    again = _cached(problem, calls)
    assert len(calls) == 2 and isinstance(again, NocLqgController)
    _cached(problem, calls)
    assert len(calls) == 2


def test_the_key_tells_inputs_apart_by_type_and_value():
    """Equal-looking inputs of different types or precision give different keys; the same
    values built again give the same key."""
    key = cache.cache_key
    assert key(x=np.float32(0.1)) != key(x=np.float64(0.1)) != key(x=0.1)
    assert key(x=np.zeros(3)) != key(x=np.zeros((3, 1))) != key(x=np.zeros(3, dtype=np.float32))
    assert key(x=1) != key(x=1.0) != key(x=True)
    assert key(r=CrankSpeedReference(2.4166)) == key(r=CrankSpeedReference(2.4166))
    assert key(r=CrankSpeedReference(2.4166)) != key(r=CrankSpeedReference(2.4166, "spin-up"))
    assert key(o=OPTIONS) == key(o=dataclasses.replace(OPTIONS))


def test_a_truncated_or_foreign_file_is_designed_again(folder, problem):
    """A file cut short (a zip without its directory) or holding arrays the controller refuses
    is ignored like an unreadable one, never raised to the run."""
    calls = []
    _cached(problem, calls)
    [stored] = (folder / "designs").glob("*.npz")
    whole = stored.read_bytes()
    stored.write_bytes(whole[:len(whole) // 2])
    _cached(problem, calls)
    assert len(calls) == 2
    with np.load(stored) as good:
        fields = {name: good[name] for name in good.files}
    fields["predictor_operators"] = np.zeros((1, 2, 3))     # a shape __post_init__ refuses
    fields["predictor_operators.none"] = np.array(False)
    with open(stored, "wb") as out:
        np.savez(out, **fields)
    again = _cached(problem, calls)
    assert len(calls) == 3 and again.predictor_operators is None


def test_a_stored_operator_table_is_the_computed_one(folder, problem, monkeypatch):
    """The ETDRK4 operator table kept on disk is the one computed (bit for bit), per step."""
    from flexmech.mechanisms.fourbar.compiled import compile_model
    from flexmech.mechanisms.fourbar.terms import operator_table

    plant = compile_model(problem[0])
    first = operator_table(plant, 0.00125, 8)
    assert len(list((folder / "etdrk4-operators").glob("*.npz"))) == 1
    again = operator_table(plant, 0.00125, 8)
    assert again.dtype == first.dtype and np.array_equal(again, first)
    operator_table(plant, 0.0025, 8)
    operator_table(plant, 0.00125, 8, prescribed=True)
    assert len(list((folder / "etdrk4-operators").glob("*.npz"))) == 3
    # the reference: computed with no cache folder at all
    monkeypatch.setattr(cache, "kernel_cache_dir", lambda: None)
    assert np.array_equal(operator_table(plant, 0.00125, 8), first)
