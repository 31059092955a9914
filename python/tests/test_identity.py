"""Python's results are the CLI's: for the same problem and options, `to_dict()` equals
the CLI's `--json` output key for key, every float bit for bit (timing durations
skipped, see conftest.timing_key), and the time series equal the CSV files the CLI
writes. The CLI's output is the independent reference: the test fails if the package
computed anything differently or converted a value inexactly."""

from __future__ import annotations

import json

import pytest

import kers_opt as ko
from conftest import REPO, assert_columns_match_csv, assert_same, run_cli

CASES = [
    # (CLI arguments, the same call in Python)
    (["simulate", "seed-charge"], lambda: ko.simulate("seed-charge")),
    (
        ["simulate", "charge", "--controller", "pi:50,1", "--cft", "2"],
        lambda: ko.simulate("charge", "pi:50,1", cft=2),
    ),
    (
        ["simulate", "discharge", "--gear", "5", "--formulation", "seed"],
        lambda: ko.simulate("discharge", gear=5, formulation="seed"),
    ),
    (
        ["simulate", "charge", "--set", "params.clutch.friction_coefficient=0.3",
         "--set", "controller=p:60"],
        lambda: ko.simulate(
            ko.Problem.builtin("charge")
            .with_set("params.clutch.friction_coefficient", 0.3)
            .with_set("controller", "p:60")
        ),
    ),
    (["solve", "min-time-charge"], lambda: ko.solve("min-time-charge")),
    (
        ["solve", "min-time-charge", "--cft", "3", "--intervals", "30",
         "--set", "constraints.rate_limit=null"],
        lambda: ko.solve(
            ko.Problem.builtin("min-time-charge").with_set("constraints.rate_limit", None),
            cft=3, intervals=30,
        ),
    ),
    (["solve", "max-boost-discharge", "--gear", "all"],
     lambda: ko.solve("max-boost-discharge", gear="all")),
    (["tune", "min-time-charge", "--controller", "pi"],
     lambda: ko.tune("min-time-charge", "pi")),
    (
        ["tune", "charge", "--controller", "p", "--method", "pso", "--seed", "7",
         "--bounds", "kp=1:5000"],
        lambda: ko.tune("charge", "p", method="pso", seed=7, bounds={"kp": (1, 5000)}),
    ),
    (["tune", "charge", "--controller", "p", "--robust"],
     lambda: ko.tune("charge", "p", robust=True)),
    (
        ["sweep", "charge", "--controller", "pi", "--kp", "10:200:20", "--ki", "0.1:100:15:log"],
        lambda: ko.sweep("charge", "pi", kp="10:200:20", ki="0.1:100:15:log"),
    ),
    (
        ["sweep", "min-time-charge", "--controller", "p", "--kp", "1:2000:12:log",
         "--robust", "--shard", "2/3"],
        lambda: ko.sweep("min-time-charge", "p", "1:2000:12:log", robust=True, shard=(2, 3)),
    ),
    (["compare", "min-time-charge"], lambda: ko.compare("min-time-charge")),
    (["pareto", "min-time-charge", "--points", "6"],
     lambda: ko.pareto("min-time-charge", points=6)),
    (["closed-loop", "min-dissipation-charge", "--cft", "3", "--controller",
      "open-loop;robust-pi;ff+pi", "--scenarios", "robust+noise", "--seed", "4"],
     lambda: ko.closed_loop("min-dissipation-charge", "open-loop;robust-pi;ff+pi",
                            scenarios="robust+noise", seed=4, cft=3)),
    (["closed-loop", "min-dissipation-charge", "--cft", "3", "--controller", "mpc",
      "--scenarios", "nominal", "--mpc-on-miss", "solve"],
     lambda: ko.closed_loop("min-dissipation-charge", "mpc", scenarios="nominal", cft=3,
                            mpc_on_miss="solve")),
]


@pytest.mark.parametrize("args,call", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_same_json_as_cli(cli, tmp_path, args, call):
    want, out = run_cli(cli, args, tmp_path / "out")
    got = call()
    skipped = assert_same(got.to_dict(), want)
    # Only timing durations may be skipped, and only where the command reports timing.
    assert all(".timing." in s or s.startswith(".timing") for s in skipped), skipped
    if args[0] in ("solve", "tune", "sweep", "pareto", "closed-loop"):
        assert skipped, "the timing section was expected and not seen"
    check_series(args[0], got, out)


def check_series(command, got, out):
    if command == "simulate":
        assert_columns_match_csv(got.trajectory, out / "trajectory.csv")
    elif command == "solve":
        files = sorted(out.glob("profile_cft*_gear*.csv"))
        assert len(files) == len(got.profiles) > 0
        for j, g in got.profiles:
            assert_columns_match_csv(got.profile(j, g), out / f"profile_cft{j}_gear{g}.csv")
    elif command == "sweep":
        assert_columns_match_csv(got.rows, out / "sweep.csv")


def test_problem_from_dict_and_file_are_the_cli_problem(cli, tmp_path):
    """A file the CLI reads, loaded by path and as a dict, gives the CLI's result (same
    content hash: the same problem after the preset merge)."""
    src = REPO / "problems" / "min-dissipation-charge.json"
    d = json.loads(src.read_text())
    d["name"] = "my-charge"
    d["scenario"]["initial_speed_kmh"] = 280.0
    f = tmp_path / "my.json"
    f.write_text(json.dumps(d))
    want, _ = run_cli(cli, ["solve", str(f), "--cft", "2"], tmp_path / "out")
    for p in (ko.Problem.from_file(f), ko.Problem.from_dict(d)):
        assert_same(ko.solve(p, cft=2).to_dict(), want)
    # to_dict round-trips to the same problem.
    p = ko.Problem.from_dict(ko.Problem.from_file(f).to_dict())
    assert_same(ko.solve(p, cft=2).to_dict(), want)


def test_the_comparison_detects_a_difference():
    """The comparison itself can fail: one ulp, a type, a key order."""
    from conftest import same

    x = 1.450932531567149
    assert same({"a": x}, {"a": x}) == []
    assert same({"a": x}, {"a": x + 2e-16})
    assert same({"a": 1}, {"a": 1.0})
    assert same({"a": 1, "b": 2}, {"b": 2, "a": 1})
    assert same({"timing": {"wall_time_s": 1.0}}, {"timing": {"wall_time_s": 2.0}}) == [
        "skipped:.timing.wall_time_s"
    ]
    assert same({"timing": {"threads": 1}}, {"timing": {"threads": 2}})
    assert same({"timing": {"c": [{"over_half_period": 1}]}},
                {"timing": {"c": [{"over_half_period": 0}]}}) == ["skipped:.timing.c[0].over_half_period"]
    assert same({"over_half_period": 1}, {"over_half_period": 0})
