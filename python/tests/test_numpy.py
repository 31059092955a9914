"""numpy values wherever Python's are taken: numpy integers for every int argument,
numpy floats for every float argument, numpy scalars and arrays inside a problem dict.
The reference is the same call with Python's int, float and list: the same result."""

from __future__ import annotations

import numpy as np
import pytest

import kers_opt as ko
from conftest import assert_same

INTS = [np.int64, np.int32, np.uint8, np.intp]


@pytest.mark.parametrize("t", INTS)
def test_numpy_ints_for_ratio_and_gear(t):
    r = ko.simulate("charge", cft=t(3), gear=t(6))
    assert (r.cft_index, r.gear) == (3, 6)
    assert_same(r.to_dict(), ko.simulate("charge", cft=3, gear=6).to_dict())


# (name, the call with int n, n) for every other int argument; each call is quick.
CALLS = [
    ("solve intervals, cft, gear", lambda n, k: ko.solve("min-time-charge", cft=k(3), gear=k(7), intervals=k(n)), 20),
    ("tune seed, max_iterations", lambda n, k: ko.tune("charge", "p", method="pso", seed=k(n), max_iterations=k(3), cft=k(3)), 5),
    ("sweep shard, cft, gear", lambda n, k: ko.sweep("charge", "p", kp="10:30:4", shard=(k(n), k(2)), cft=k(2), gear=k(7)), 2),
    ("closed_loop seed, cft, gear", lambda n, k: ko.closed_loop("min-dissipation-charge", "p:50", scenarios="robust+noise", seed=k(n), cft=k(3), gear=k(7)), 4),
    ("design cft (solve)", lambda n, k: ko.design("min-time-charge", {"params.mass_kg": [760]}, cft=k(n)), 3),
    ("design gear (simulate)", lambda n, k: ko.design("charge", {"params.mass_kg": [760]}, run="simulate", gear=k(n)), 6),
    ("static gear", lambda n, k: ko.static("discharge", gear=k(n)), 4),
]


@pytest.mark.parametrize("name,call,n", CALLS, ids=[c[0] for c in CALLS])
def test_numpy_ints_everywhere(name, call, n):
    assert_same(call(n, np.int64).to_dict(), call(n, int).to_dict())


def test_pareto_points_take_a_numpy_int():
    with pytest.raises(ko.KersInputError) as info:
        ko.pareto("min-time-charge", points=np.int64(1))
    assert info.value.path == "points" and info.value.value == 1  # the range check, not the type


@pytest.mark.parametrize("t", [np.float64, np.float32])
def test_numpy_floats_for_the_sample_period(t):
    got = ko.closed_loop("min-dissipation-charge", "p:50", scenarios="nominal", sample_ms=t(2.0), cft=3)
    want = ko.closed_loop("min-dissipation-charge", "p:50", scenarios="nominal", sample_ms=2.0, cft=3)
    assert got.sample_ms == 2.0
    assert_same(got.to_dict(), want.to_dict())


@pytest.mark.parametrize(
    "kwargs,path",
    [({"cft": np.bool_(True)}, "cft"), ({"cft": np.float64(3.0)}, "cft"), ({"gear": 7.0}, "gear")],
)
def test_numpy_bools_and_floats_are_not_ints(kwargs, path):
    with pytest.raises(ko.KersInputError) as info:
        ko.simulate("charge", **kwargs)
    assert info.value.path == path


@pytest.mark.parametrize("v", [True, np.bool_(True), "1", [1.0]])
def test_a_sample_period_is_a_number(v):
    with pytest.raises(ko.KersInputError) as info:
        ko.closed_loop("min-dissipation-charge", "p:50", scenarios="nominal", sample_ms=v, cft=3)
    assert info.value.path == "sample_ms" and "number" in info.value.allowed


def _numpy(v):
    """Every number of a JSON-like value as a numpy scalar, every list of numbers as an
    array (as a DataFrame or a computation would hand them over)."""
    if isinstance(v, dict):
        return {k: _numpy(x) for k, x in v.items()}
    if isinstance(v, list):
        if v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            return np.array(v)
        return [_numpy(x) for x in v]
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    return np.int64(v) if isinstance(v, int) else np.float64(v)


def test_from_dict_takes_numpy_values_nested():
    p = ko.Problem.builtin("min-time-charge")
    d = _numpy(p.to_dict())
    assert isinstance(d["params"]["cft_ratios"], np.ndarray)
    q = ko.Problem.from_dict(d)
    assert q.to_dict() == p.to_dict()
    assert ko.simulate(q).provenance.content_hash == ko.simulate(p).provenance.content_hash


def test_with_set_takes_numpy_values():
    p = ko.Problem.builtin("charge")
    ratios = np.array(p.to_dict()["params"]["cft_ratios"]) * 1.0
    q = p.with_set("params.cft_ratios", ratios).with_set("scenario.gear", np.int64(6))
    assert q.to_dict()["params"]["cft_ratios"] == list(ratios) and q.to_dict()["scenario"]["gear"] == 6
