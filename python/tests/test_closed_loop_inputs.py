"""closed_loop's controllers as a list, and its scenarios as a list of dicts: the same
runs as the ';'-separated text and the scenario file the CLI reads."""

from __future__ import annotations

import json

import numpy as np
import pytest

import kers_opt as ko
from conftest import assert_same, run_cli

SCENARIOS = [
    {"name": "slippery", "friction_factor": 0.8},
    {"mass_factor": 1.05, "speed_factor": 0.9, "wheel_speed_noise_rad_s": 0.05},
    {"friction_factor": 1.2, "actuator_time_constant_s": 0.01},
]


def test_controllers_as_a_list_are_the_specs_joined():
    kw = dict(scenarios="nominal", cft=3)
    got = ko.closed_loop("min-dissipation-charge", controllers=["p:50", "pi:50,1"], **kw)
    want = ko.closed_loop("min-dissipation-charge", "p:50;pi:50,1", **kw)
    assert [c.name for c in got.controllers] == ["p:50", "pi:50,1"]
    assert_same(got.to_dict(), want.to_dict())


@pytest.mark.parametrize("controllers,value", [([], "[]"), (["p:50", 5], "5"), ("zzz", "zzz"),
                                               (["p:50", "q:1"], "q:1")])
def test_bad_controllers_name_the_argument(controllers, value):
    with pytest.raises(ko.KersInputError) as info:
        ko.closed_loop("min-dissipation-charge", controllers, scenarios="nominal", cft=3)
    assert info.value.path == "controllers" and value in str(info.value.value), repr(info.value)


def test_scenarios_as_a_list_are_the_scenario_file(cli, tmp_path):
    f = tmp_path / "plants.json"
    f.write_text(json.dumps({"scenarios": SCENARIOS}))
    want, _ = run_cli(cli, ["closed-loop", "min-dissipation-charge", "--cft", "3", "--controller",
                            "p:50;robust-pi", "--scenarios", str(f)], tmp_path / "o")
    listed = [dict(s) for s in SCENARIOS]
    listed[0]["friction_factor"] = np.float64(0.8)
    got = ko.closed_loop("min-dissipation-charge", ["p:50", "robust-pi"], scenarios=listed, cft=3)
    assert [s.name for s in got.scenarios][0] == "slippery"
    assert_same(got.to_dict(), want)
    # The file's path, as str or Path, is the same run.
    by_file = ko.closed_loop("min-dissipation-charge", ["p:50"], scenarios=f, cft=3)
    assert_same(by_file.to_dict()["scenarios"], want["scenarios"])


@pytest.mark.parametrize(
    "scenarios,path,allowed",
    [
        ([{"friction_factor": 20}], "scenarios[0].friction_factor", "0.1 to 10"),
        ([{}, {"friction": 0.8}], "scenarios[1].friction", "unknown field"),
        ([], "scenarios", "1 to 1000"),
        ({"scenarios": SCENARIOS}, "scenarios", "list of scenarios"),
        ([0.8], "scenarios[0]", "must be an object"),
        (5, "scenarios", "list of scenarios"),
    ],
)
def test_bad_scenarios_name_the_field(scenarios, path, allowed):
    with pytest.raises(ko.KersInputError) as info:
        ko.closed_loop("min-dissipation-charge", "p:50", scenarios=scenarios, cft=3)
    assert info.value.path == path and allowed in info.value.allowed, repr(info.value)


def test_a_scenario_field_of_the_wrong_type_gives_its_value():
    """The value given, and no line and column of a text the user never wrote."""
    with pytest.raises(ko.KersInputError) as info:
        ko.closed_loop("min-dissipation-charge", "p:50", scenarios=[{}, {"mass_factor": "1.05"}], cft=3)
    e = info.value
    assert (e.path, e.value) == ("scenarios[1].mass_factor", '"1.05"'), repr(e)
    assert "line" not in str(e) and "column" not in str(e), str(e)
