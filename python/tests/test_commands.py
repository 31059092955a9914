"""design, static and report: the CLI commands of the same names, as functions. The
CLI's output is the reference (its JSON, its CSV files, its figures' names), and where
a second method exists it is checked too: a design point is the single run with the
same override, the static energy follows the square law of an inelastic collision."""

from __future__ import annotations

import numpy as np
import pytest

import kers_opt as ko
from conftest import assert_columns_match_csv, assert_same, run_cli


@pytest.mark.parametrize(
    "args,call",
    [
        (["design", "min-time-charge", "--vary", "params.inertia.flywheel_kgm2=0.02:0.03:2",
          "--vary", "params.mass_kg=700:800:2", "--cft", "3"],
         lambda: ko.design("min-time-charge", {"params.inertia.flywheel_kgm2": "0.02:0.03:2",
                                               "params.mass_kg": "700:800:2"}, cft=3)),
        (["design", "charge", "--vary", "params.clutch.friction_coefficient=0.3:0.5:3",
          "--run", "tune", "--controller", "p", "--set", "scenario.horizon_s=4"],
         lambda: ko.design(ko.Problem.builtin("charge").with_set("scenario.horizon_s", 4),
                           {"params.clutch.friction_coefficient": "0.3:0.5:3"}, run="tune",
                           controller="p")),
        (["design", "charge", "--vary", "params.mass_kg=700:800:3", "--run", "simulate",
          "--controller", "pi:50,1", "--metric", "slip-loss", "--shard", "1/1"],
         lambda: ko.design("charge", {"params.mass_kg": "700:800:3"}, run="simulate",
                           controller="pi:50,1", metric="slip-loss", shard=(1, 1))),
        (["design", "lap", "--vary", "lap.energy_per_lap_j=200000:400000:2", "--run", "lap",
          "--strategy", "fcfb"],
         lambda: ko.design("lap", {"lap.energy_per_lap_j": "200000:400000:2"}, run="lap",
                           strategy="fcfb")),
    ],
    ids=["solve-2-axes", "tune", "simulate", "lap"],
)
def test_design_is_the_cli_design(cli, tmp_path, args, call):
    want, _ = run_cli(cli, args, tmp_path / "o")
    d = call()
    skipped = assert_same(d.to_dict(), want)
    assert skipped and all(s.startswith(".timing") for s in skipped), skipped


def test_a_design_point_is_the_single_run():
    """Each point of a simulate study is simulate() on the problem with that value set;
    grid()[i, k] is the point with the first axis's i-th and the second's k-th value."""
    masses, mus = [700.0, 760.0, 820.0], [0.3, 0.4]
    d = ko.design("charge", {"params.mass_kg": masses, "params.clutch.friction_coefficient": mus},
                  run="simulate")
    g = d.grid()
    assert g.shape == (3, 2)
    base = ko.Problem.builtin("charge")
    for i, m in enumerate(masses):
        for k, mu in enumerate(mus):
            p = base.with_set("params.mass_kg", m).with_set("params.clutch.friction_coefficient", mu)
            assert g[i, k] == ko.simulate(p).end_time_s  # the metric: event time
    df = d.to_dataframe()
    assert list(df["params.mass_kg"]) == masses * 2 and df["outcome"].eq("simulate").all()


def test_design_refuses_options_its_run_does_not_take():
    with pytest.raises(ko.KersInputError) as info:
        ko.design("min-time-charge", {"params.mass_kg": [760]}, metric="slip-loss")
    assert info.value.path == "metric"
    with pytest.raises(ko.KersInputError) as info:
        ko.design("charge", {"params.mass_kg": [760]}, run="optimise")
    assert info.value.path == "run"
    with pytest.raises(ko.KersInputError) as info:
        ko.design("charge", ["params.mass_kg"], run="simulate")
    assert info.value.path == "vary"
    with pytest.raises(ko.KersInputError) as info:
        ko.design(ko.Problem.builtin("charge").with_set("params.mass_kg", 700),
                  {"params.mass_kg": [760]}, run="simulate")
    assert info.value.path == "problem.overrides" and "params.mass_kg" in str(info.value)
    with pytest.raises(ko.KersInputError) as info:
        ko.design("lap", {"lap.energy_per_lap_j": [4e5]}, run="lap", cft=3)
    assert info.value.path == "cft"
    with pytest.raises(ko.KersInputError) as info:
        ko.design("charge", {"params.mass_kg": [760]}, run="simulate", strategy="fcfb")
    assert info.value.path == "strategy"
    with pytest.raises(ko.KersInputError) as info:
        ko.design("charge", {"params.mass_kg": [760]}, run="lap")
    assert "lap" in str(info.value)


@pytest.mark.parametrize("args,kw", [(["charge"], {}), (["discharge", "--preset", "seed", "--gear", "5"],
                                                         {"preset": "seed", "gear": 5})])
def test_static_is_the_cli_static(cli, tmp_path, args, kw):
    want, out = run_cli(cli, ["static", *args], tmp_path / "o")
    s = ko.static(args[0], **kw)
    del want["files"]
    assert_same(s.to_dict(), want)
    assert_columns_match_csv(s.curves, out / "curves.csv")
    assert_columns_match_csv(s.bivariate, out / "bivariate.csv")


def test_static_charge_energy_is_quadratic_in_the_speed():
    """An inelastic collision keeps the ratio of the energies: the flywheel's energy after
    the engagement grows as v_0² (report eq 26)."""
    c = ko.static("charge").curves
    for tau in set(c["tau_cvt"]):
        for j in set(c["cft_index"]):
            on = (c["tau_cvt"] == tau) & (c["cft_index"] == j) & (c["x"] > 0)
            k = c["energy_j"][on] / c["x"][on] ** 2
            assert np.allclose(k, k[0], rtol=1e-12, atol=0)


def test_static_refuses_bad_input():
    for kw, path in [({"mode": "brake"}, "mode"), ({"mode": "charge", "preset": "wet"}, "preset"),
                     ({"mode": "charge", "gear": 9}, "gear"), ({"mode": "charge", "gear": 1.5}, "gear")]:
        with pytest.raises(ko.KersInputError) as info:
            ko.static(**kw)
        assert info.value.path == path, repr(info.value)


def test_report_is_the_figures_the_cli_draws(cli, tmp_path):
    import subprocess

    out = tmp_path / "o"
    subprocess.run([str(cli), "report", "seed", "--out", str(out)], check=True, capture_output=True)
    r = ko.report("seed")
    assert [f.name for f in r.figures] == sorted(p.stem for p in out.glob("*.svg"))
    for f in r.figures:
        assert f.title and f.x_label and f.y_label and f.curves
        for c in f.curves:
            assert len(c.x) == len(c.y) > 10 and np.all(np.diff(c.x) >= 0)
            assert np.all(np.isfinite(c.y))
    # Every charge run of Fig. 24 starts from the same trigger state: the same speed.
    f = r.figure("fig24_with_without_kers")
    assert len({c.y[0] for c in f.curves}) == 1
    with pytest.raises(KeyError):
        r.figure("fig99")
    with pytest.raises(ko.KersInputError):
        ko.report("other")
