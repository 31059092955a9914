"""Axis arguments (a sweep's kp, ki, kd; a design study's vary): a list is the values
themselves, a str the range syntax A:B:N[:log], anything else is refused. The reference
for a list is the CLI's range that gives the same values (10:30:3 is 10, 20, 30
exactly): the same points, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import kers_opt as ko
from conftest import assert_same, read_csv_columns, run_cli


def test_a_list_is_the_gains_themselves(cli, tmp_path):
    """kp=[10, 20, 30] is three points, 10, 20 and 30 (not a range from 10 to 20 in 30
    points), each the point the CLI's 10:30:3 computes."""
    want, _ = run_cli(cli, ["sweep", "charge", "--controller", "p", "--kp", "10:30:3"], tmp_path / "o")
    s = ko.sweep("charge", "p", kp=[10, 20, 30])
    assert s.points == 3 and list(s.rows["kp"]) == [10.0, 20.0, 30.0]
    assert list(s.axis("kp")) == [10.0, 20.0, 30.0]
    assert_same(s.to_dict(), want)


def test_values_keep_their_order_and_mix_with_ranges(cli, tmp_path):
    """Each point of a list grid (in the list's order) is the CLI's point with the same
    gains, read from its sweep.csv."""
    _, out = run_cli(cli, ["sweep", "charge", "--controller", "pi", "--kp", "10:30:3",
                           "--ki", "0.5:2:2"], tmp_path / "o")
    ref = read_csv_columns(out / "sweep.csv")
    by_gains = {(float(a), float(b)): float(c) for a, b, c in zip(ref["kp"], ref["ki"], ref["cost"])}
    s = ko.sweep("charge", "pi", kp=np.array([30, 10]), ki="0.5:2:2")
    assert s.grid("kp").shape == (2, 2) and list(s.axis("kp")) == [30.0, 10.0]
    assert list(s.rows["kp"]) == [30.0, 30.0, 10.0, 10.0]
    for kp, ki, cost in zip(s.rows["kp"], s.rows["ki"], s.rows["cost"]):
        assert by_gains[(kp, ki)] == cost


@pytest.mark.parametrize(
    "kp,shown",
    [
        ((10, 20, 30), "(10, 20, 30)"),   # a tuple: three gains or a range? refused
        (5, "5"),
        ({"a": 1}, "{'a': 1}"),
        (range(10, 40, 10), "range(10, 40, 10)"),
        (np.zeros((2, 2)), "array"),
    ],
)
def test_anything_but_a_list_or_a_str_is_refused(kp, shown):
    with pytest.raises(ko.KersInputError) as info:
        ko.sweep("charge", "p", kp=kp)
    e = info.value
    assert e.path == "kp" and shown in str(e.value), repr(e)
    assert "list" in e.allowed and "A:B:N" in e.allowed, e.allowed


@pytest.mark.parametrize(
    "kp,why",
    [([], "1 to"), ([10, -1], ">= 0"), ([10, float("nan")], "finite"), ([10, 20, 10], "once"),
     ([10, "20"], "list"), ([True, 20], "list")],
)
def test_bad_values_are_refused_with_the_reason(kp, why):
    with pytest.raises(ko.KersInputError) as info:
        ko.sweep("charge", "p", kp=kp)
    assert info.value.path == "kp" and why in info.value.allowed, repr(info.value)


def test_values_for_a_gain_the_family_lacks_are_refused():
    with pytest.raises(ko.KersInputError) as info:
        ko.sweep("charge", "p", kp=[10], ki=[1, 2])
    assert info.value.path == "ki" and "this is p" in info.value.allowed


def test_a_design_axis_takes_values_too(cli, tmp_path):
    """vary={"params.mass_kg": [700, 760]} is the CLI's --vary params.mass_kg=700:760:2
    (the same values); only the axis's `range` says how they were given."""
    want, _ = run_cli(cli, ["design", "charge", "--vary", "params.mass_kg=700:760:2",
                            "--run", "simulate"], tmp_path / "o")
    d = ko.design("charge", {"params.mass_kg": [700, 760]}, run="simulate")
    got = d.to_dict()
    assert got["axes"][0]["range"] == "700,760"
    got["axes"][0]["range"] = want["axes"][0]["range"]
    assert_same(got, want)
    with pytest.raises(ko.KersInputError) as info:
        ko.design("charge", {"params.mass_kg": (700, 760, 2)}, run="simulate")
    assert info.value.path == "vary[params.mass_kg]" and "list" in info.value.allowed
    with pytest.raises(ko.KersInputError) as info:
        ko.design("charge", {"params.mass_kg": [700, 700]}, run="simulate")
    assert info.value.path == "vary[params.mass_kg]" and "once" in info.value.allowed
