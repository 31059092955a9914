"""The package runs on the ratio and gear the command line does: the optimum's where the
problem has an objective, else the scenario's, cft= and gear= winning, and says which."""

from __future__ import annotations

import kers_opt as ko


def _chosen(r) -> tuple:
    return (r.cft_index, r.gear, r["cft_source"], r["gear_source"])


def test_every_function_runs_on_the_optimum_ratio():
    best = ko.solve("min-dissipation-charge").best
    assert best.cft_index != 0  # scenario.cft_index: the two must differ to tell them apart
    want = (best.cft_index, best.gear, "optimum", "optimum")
    p = "min-dissipation-charge"
    for r in [ko.simulate(p), ko.tune(p, "p"), ko.sweep(p, "p", kp=[10, 50, 100]),
              ko.pareto(p, points=2)]:
        assert _chosen(r) == want


def test_without_an_objective_the_scenario_ratio_and_cft_wins():
    charge = ko.Problem.builtin("charge").with_set("scenario.cft_index", 2)
    assert _chosen(ko.sweep(charge, "p", kp=[10, 50])) == (2, 7, "scenario", "scenario")
    assert _chosen(ko.simulate(charge, cft=1)) == (1, 7, "asked", "scenario")
