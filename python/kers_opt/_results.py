"""Result objects: thin typed views of the command line's JSON.

Each result holds the very dict ``json.loads`` gives for the CLI's ``--json`` output of
the same run (``to_dict()`` returns a copy of it), with its main fields as typed
attributes; any other key is reachable as an attribute too (``r.some_key``) or by
subscript (``r["from"]`` for keys that are Python keywords). Nested JSON objects are
:class:`Record` views; time series are dicts of numpy float64 arrays.
"""

from __future__ import annotations

import copy
from typing import Any, Iterator

import numpy as np


def _wrap(v: Any) -> Any:
    if isinstance(v, dict):
        return Record(v)
    if isinstance(v, list):
        return [_wrap(x) for x in v]
    return v


class Record:
    """A read-only view of a JSON object: keys as attributes and by subscript."""

    __slots__ = ("_d",)

    def __init__(self, d: dict):
        object.__setattr__(self, "_d", d)

    def __getattr__(self, name: str) -> Any:
        try:
            return _wrap(self._d[name])
        except KeyError:
            raise AttributeError(
                f"{type(self).__name__} has no field {name!r} (fields: {', '.join(self._d)})"
            ) from None

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is read-only")

    def __getitem__(self, key: str) -> Any:
        return _wrap(self._d[key])

    def __contains__(self, key: object) -> bool:
        return key in self._d

    def __iter__(self) -> Iterator[str]:
        return iter(self._d)

    def __len__(self) -> int:
        return len(self._d)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Record) and self._d == other._d

    __hash__ = None  # type: ignore[assignment]

    def keys(self) -> list[str]:
        """The JSON keys, in the CLI's order."""
        return list(self._d)

    def __dir__(self) -> list[str]:
        return sorted(set(super().__dir__()) | {k for k in self._d if k.isidentifier()})

    def to_dict(self) -> dict:
        """A deep copy of the JSON object, exactly as the CLI's JSON parses."""
        return copy.deepcopy(self._d)

    def __repr__(self) -> str:
        items = []
        for k, v in self._d.items():
            if isinstance(v, (dict, list)):
                v = "{...}" if isinstance(v, dict) else f"[{len(v)} items]"
            else:
                v = repr(v)
            items.append(f"{k}={v}")
        text = ", ".join(items)
        if len(text) > 300:
            text = text[:297] + "..."
        return f"{type(self).__name__}({text})"


class _Field:
    """A typed attribute of a result, read from its JSON key of the same name."""

    def __init__(self, doc: str):
        self.__doc__ = doc

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:
            return self
        return _wrap(obj._d[self.name])


def _frame(rows: Any):
    try:
        import pandas as pd
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_dataframe() needs pandas: pip install pandas") from e
    return pd.DataFrame(rows)


def _scalars(d: dict) -> dict:
    """The fields of a JSON object that are not objects or lists (a table row)."""
    return {k: v for k, v in d.items() if not isinstance(v, (dict, list))}


class SimResult(Record):
    """One simulated event (``kers-opt simulate --json``, summary.json), and its trajectory.

    ``trajectory`` holds the columns of the CLI's trajectory.csv (about 2000 samples):
    ``t_s`` (time from the start of the run, s), ``t_since_trigger_s``, ``phase``
    (list of str), ``speed_kmh``, ``flywheel_rpm``, ``normal_force_n``, the plate speeds
    ``w_cv_rad_s`` and ``w_ck_rad_s``, ``slip_rad_s``, the energy ledger columns, ...
    """

    __slots__ = ("trajectory",)
    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    controller: str = _Field("The controller's spec (as `controller=` takes it).")  # type: ignore[assignment]
    cft_index: int = _Field("CFT ratio index j of the run.")  # type: ignore[assignment]
    tau_k: float = _Field("Its CFT ratio tau_k,j (-).")  # type: ignore[assignment]
    gear: int = _Field("The gear of the run.")  # type: ignore[assignment]
    lockup_time_s: float | None = _Field("Time from the trigger to lock-up, s (None: never).")  # type: ignore[assignment]
    end_time_s: float = _Field("Time from the trigger to the end of the KERS event, s.")  # type: ignore[assignment]
    end_reason: str = _Field("Why the event ended (full_charge, ...).")  # type: ignore[assignment]
    final_speed_kmh: float = _Field("Vehicle speed at the end of the run, km/h.")  # type: ignore[assignment]
    flywheel_energy_j: float = _Field("1/2 J_f w_f^2 at the end of the run, J.")  # type: ignore[assignment]
    slip_loss_j: float = _Field("Clutch loss of the slip phase, J.")  # type: ignore[assignment]
    constraints: Record = _Field("Every constraint of the problem judged on this run (met, checks).")  # type: ignore[assignment]

    def __init__(self, d: dict, trajectory: dict):
        super().__init__(d)
        object.__setattr__(self, "trajectory", trajectory)

    def to_dataframe(self):
        """The trajectory as a pandas DataFrame (one row per sample)."""
        return _frame(self.trajectory)


class Solution(Record):
    """Every (ratio, gear) combination solved and ranked (``kers-opt solve --json``,
    solution.json), with the profiles of the CLI's profile_cft<J>_gear<G>.csv files.

    ``combinations`` are ranked: solved ones by objective, then the rest; ``best`` names
    the first. ``converged`` is False when the best combination is not solved or the
    ranking is not conclusive (the CLI's exit code 3); the result is still returned.
    """

    __slots__ = ("converged", "profiles", "baselines")
    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    objective_name: str = _Field("The objective (min-time, min-dissipation, ...).")  # type: ignore[assignment]
    objective_unit: str = _Field("Its unit: s, J or km/h.")  # type: ignore[assignment]
    sense: str = _Field("minimise or maximise.")  # type: ignore[assignment]
    best: Record | None = _Field("The best combination: cft_index, tau_k, gear, objective, status.")  # type: ignore[assignment]
    caveat: str | None = _Field("Why the ranking is not conclusive, if it is not.")  # type: ignore[assignment]
    combinations: list = _Field("Every combination, ranked (status, objective, lockup_time_s, ...).")  # type: ignore[assignment]

    def __init__(self, d: dict, converged: bool, profiles: dict, baselines: dict):
        super().__init__(d)
        object.__setattr__(self, "converged", converged)
        object.__setattr__(self, "profiles", profiles)
        object.__setattr__(self, "baselines", baselines)

    def _key(self, cft: int | None, gear: int | None) -> tuple[int, int]:
        best = self._d.get("best")
        if best is None and (cft is None or gear is None):
            raise LookupError("no best combination: pass cft= and gear=")
        return (best["cft_index"] if cft is None else cft, best["gear"] if gear is None else gear)

    def profile(self, cft: int | None = None, gear: int | None = None) -> dict:
        """The optimal profile of a combination (default: the best) as numpy columns:
        t_s (time since the trigger, s), phase, normal_force_n (N), kers_torque_nm,
        w_w_rad_s, w_f_rad_s, speed_kmh, flywheel_rpm, slip_rad_s, w_cv_rad_s, w_ck_rad_s,
        clutch_loss_j, flywheel_energy_j. KeyError if that combination has no profile
        (not solved)."""
        return self.profiles[self._key(cft, gear)]

    def baseline(self, cft: int | None = None, gear: int | None = None) -> dict:
        """The trajectory of the problem's baseline controller (p:50) on a combination
        (default: the best), the same columns as ``SimResult.trajectory``."""
        return self.baselines[self._key(cft, gear)]

    def to_dataframe(self):
        """The ranking as a pandas DataFrame: one row per combination, its scalar fields."""
        return _frame([_scalars(c) for c in self._d["combinations"]])


class TuneResult(Record):
    """Gains tuned against the simulator (``kers-opt tune --json``, tune.json)."""

    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    controller: str = _Field("The controller family: p, pi or pid.")  # type: ignore[assignment]
    gains: Record = _Field("The tuned gains: kp (and ki, kd).")  # type: ignore[assignment]
    cost: float = _Field("The tuner's cost at the gains (objective plus penalties).")  # type: ignore[assignment]
    objective: float = _Field("The problem's own objective at the gains (no penalty).")  # type: ignore[assignment]
    feasible: bool = _Field("Whether the tuned run meets every constraint.")  # type: ignore[assignment]
    converged: bool = _Field("Whether the argmin solver converged.")  # type: ignore[assignment]
    gap_to_optimum_rel: float | None = _Field("(objective - optimum) / |optimum|, in the objective's sense.")  # type: ignore[assignment]
    at_bounds: list = _Field("Gains that ended on a search bound (widen bounds= and tune again).")  # type: ignore[assignment]

    def to_dataframe(self):
        """The flat range of each gain (within 0.1 % of the best cost) as a DataFrame."""
        return _frame(self._d["flat_ranges"])


class SweepResult(Record):
    """A gain grid (``kers-opt sweep --json``, sweep.json) with every point's row
    (``rows``: the columns of the CLI's sweep.csv: index, kp, ki, kd, end_reason,
    reached_target, lockup_time_s, event_time_s, slip_loss_j, ..., value, violation,
    cost)."""

    __slots__ = ("rows",)
    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    controller: str = _Field("The controller family: p, pi or pid.")  # type: ignore[assignment]
    metric: str = _Field("What the points are ranked by.")  # type: ignore[assignment]
    axes: list = _Field("The swept gains: gain, from, to, n, log.")  # type: ignore[assignment]
    points: int = _Field("Grid points evaluated.")  # type: ignore[assignment]
    best: Record | None = _Field("The best point: index, gains, value, cost.")  # type: ignore[assignment]
    baseline: Record = _Field("The problem's baseline controller on the same cost.")  # type: ignore[assignment]
    timing: Record = _Field("wall_time_s, threads, simulations_per_s (differ run to run).")  # type: ignore[assignment]

    def __init__(self, d: dict, rows: dict):
        super().__init__(d)
        object.__setattr__(self, "rows", rows)

    def grid(self, column: str = "cost") -> np.ndarray:
        """A column as an array shaped by the axes (kp outermost): shape (n_kp,) for one
        gain, (n_kp, n_ki) for two, ready for a heatmap (``imshow(r.grid().T)``).
        Not for a shard (its rows are part of the grid)."""
        shape = tuple(a["n"] for a in self._d["axes"])
        values = np.asarray(self.rows[column])
        if values.size != int(np.prod(shape)):
            raise ValueError(f"{values.size} rows do not fill the grid {shape} (a shard?)")
        return values.reshape(shape)

    def axis(self, gain: str) -> np.ndarray:
        """The swept values of ``gain`` ("kp", "ki" or "kd"), in grid order."""
        names = [a["gain"] for a in self._d["axes"]]
        shape = tuple(a["n"] for a in self._d["axes"])
        k = names.index(gain)
        col = np.asarray(self.rows[gain]).reshape(shape)
        return col[tuple(slice(None) if i == k else 0 for i in range(len(shape)))]

    def to_dataframe(self):
        """Every grid point as a pandas DataFrame (the CLI's sweep.csv)."""
        return _frame(self.rows)


class Comparison(Record):
    """The optimum against the report's baselines and the tuned P, PI, PID on one ratio
    and gear (``kers-opt compare --json``, compare.json); ``trajectories`` maps each
    row's name to its run's columns (as ``SimResult.trajectory``)."""

    __slots__ = ("trajectories",)
    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    cft_index: int = _Field("The ratio every row runs on.")  # type: ignore[assignment]
    gear: int = _Field("The gear every row runs in.")  # type: ignore[assignment]
    optimum_status: str = _Field("The OCP's status on that ratio and gear.")  # type: ignore[assignment]
    rows: list = _Field("The rows: name, kind, controller, objective, gap_to_optimum_rel, ...")  # type: ignore[assignment]

    def __init__(self, d: dict, trajectories: dict):
        super().__init__(d)
        object.__setattr__(self, "trajectories", trajectories)

    def to_dataframe(self):
        """The table as a pandas DataFrame: one row per controller, its scalar fields."""
        return _frame([_scalars(r) for r in self._d["rows"]])


class ParetoFront(Record):
    """The lock-up-time vs slip-loss front (``kers-opt pareto --json``, front.json)."""

    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    cft_index: int = _Field("The ratio of the front.")  # type: ignore[assignment]
    gear: int = _Field("Its gear.")  # type: ignore[assignment]
    fastest_lockup_s: float = _Field("The fastest possible lock-up, s.")  # type: ignore[assignment]
    points: list = _Field("The front: deadline_s, status, lockup_time_s, slip_loss_j, grid.")  # type: ignore[assignment]
    monotone: bool = _Field("Whether slip loss falls as the deadline grows.")  # type: ignore[assignment]
    controllers: list = _Field("Each controller on the same axes: lockup_time_s, slip_loss_j, above_front_rel.")  # type: ignore[assignment]

    def column(self, key: str, of: str = "points") -> np.ndarray:
        """A field of every front point (or of every controller, ``of="controllers"``) as
        a float64 array, None as NaN: ``f.column("slip_loss_j")``."""
        return np.array(
            [np.nan if r[key] is None else r[key] for r in self._d[of]], dtype=np.float64
        )

    def to_dataframe(self):
        """The front's points as a pandas DataFrame."""
        return _frame(self._d["points"])


class ClosedLoopResult(Record):
    """Every controller in the sampled loop over a scenario set (``kers-opt closed-loop
    --json``, closed_loop.json)."""

    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    cft_index: int = _Field("The ratio run.")  # type: ignore[assignment]
    gear: int = _Field("Its gear.")  # type: ignore[assignment]
    sample_ms: float = _Field("The sample period, ms.")  # type: ignore[assignment]
    scenarios: list = _Field("The true plants: factors, noise, the clairvoyant optimum.")  # type: ignore[assignment]
    controllers: list = _Field("Each controller: law, results per scenario, mean and worst, gaps.")  # type: ignore[assignment]
    worst_scenario: int = _Field("The scenario the time plots show.")  # type: ignore[assignment]
    timing: Any = _Field("Compute time per sample (median, p99, max in µs) and wall time.")  # type: ignore[assignment]

    def to_dataframe(self):
        """A row per controller and scenario: lockup_time_s, slip_loss_j, objective,
        feasible, gap_to_clairvoyant_rel, missed (the table of closed_loop.csv)."""
        rows = []
        for c in self._d["controllers"]:
            for r in c["results"]:
                row = {"controller": c["name"], "scenario_name": self._d["scenarios"][r["scenario"]]["name"]}
                row.update({k: v for k, v in r.items() if k != "constraints"})
                rows.append(row)
        return _frame(rows)


class DesignResult(Record):
    """A design study (``kers-opt design --json``, design.json): one or two problem fields
    varied over a grid, every point run through solve, tune, simulate or a lap.

    ``values`` holds each point's headline value in point order (the best objective of a
    solve, the tuned objective, the metric of a simulation; NaN where a point has none:
    not solved, infeasible, refused); ``grid()`` shapes it by the axes."""

    __slots__ = ("values",)
    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    run: str = _Field("What each point runs: solve, tune, simulate or lap.")  # type: ignore[assignment]
    scoring: Record = _Field("What the points are scored by: name, unit, sense.")  # type: ignore[assignment]
    axes: list = _Field("The axes: path, range (or the values listed), values; the first fastest.")  # type: ignore[assignment]
    points: list = _Field("Every point run: index, values, content_hash, outcome.")  # type: ignore[assignment]
    best: Record | None = _Field("The best point: index, values, value (and cft_index, gear).")  # type: ignore[assignment]
    continuation: Record | None = _Field("What warm starts saved (solve studies).")  # type: ignore[assignment]
    timing: Record = _Field("wall_time_s, threads (differ run to run).")  # type: ignore[assignment]

    def __init__(self, d: dict, values: list):
        super().__init__(d)
        object.__setattr__(
            self, "values", np.array([np.nan if v is None else v for v in values], dtype=np.float64)
        )

    def grid(self) -> np.ndarray:
        """The headline values shaped by the axes: (n_1,) for one axis, (n_1, n_2) for
        two, ``grid()[i, k]`` at the first axis's i-th and the second's k-th value. Not
        for a shard (its points are part of the study)."""
        shape = [len(a["values"]) for a in self._d["axes"]]
        if self.values.size != int(np.prod(shape)):
            raise ValueError(f"{self.values.size} points do not fill the grid {tuple(shape)} (a shard?)")
        return self.values.reshape(shape[::-1]).T

    def to_dataframe(self):
        """A row per point: index, each axis's field, value (the headline), outcome (solve,
        tune, simulate or refused) and the outcome's own fields (a solve's best
        combination; a refusal's reason)."""
        rows = []
        paths = [a["path"] for a in self._d["axes"]]
        for p, value in zip(self._d["points"], self.values):
            row = {"index": p["index"], **dict(zip(paths, p["values"])), "value": value}
            (kind, what), = p["outcome"].items()
            row["outcome"] = kind
            if kind == "refused":
                row["reason"] = what
            elif kind == "solve":
                row.update(_scalars(what.get("best") or {}))
                row["caveat"] = what.get("caveat")
            else:
                row.update(_scalars(what))
            rows.append(row)
        return _frame(rows)


class StaticResult(Record):
    """The engagement as an inelastic collision (``kers-opt static MODE --json``): the
    feasible CVT curve, the best CFT ratio and the energy each ratio transfers, with the
    curves the CLI plots (report Figs 16-19) as numpy columns.

    ``curves`` (x, tau_cvt, cft_index, tau_k, energy_j, speed, fraction): every tau_cvt
    bound and every ratio over the range of x (discharge: the initial flywheel speed
    w_f,0 in rpm, speed = vehicle speed gained in km/h; charge: the initial vehicle speed
    v_0 in km/h, speed = flywheel speed after the engagement in rpm); ``bivariate``: the
    energy over tau_cvt for each ratio at the top of the range."""

    __slots__ = ("curves", "bivariate")
    mode: str = _Field("charge or discharge.")  # type: ignore[assignment]
    preset: str = _Field("The parameter preset: default or seed.")  # type: ignore[assignment]
    gear: int = _Field("The gear whose engine inertia the vehicle side includes.")  # type: ignore[assignment]
    feasible_tau_cvt: float = _Field("The CVT ratio the engagement can use (the bound it starts beyond).")  # type: ignore[assignment]
    best_cft_index: int = _Field("The CFT ratio transferring the most energy on that curve.")  # type: ignore[assignment]
    best_tau_k: float = _Field("Its ratio tau_k.")  # type: ignore[assignment]
    energy_by_cft_j: list = _Field("Energy transferred by each CFT ratio at the top of the range, J.")  # type: ignore[assignment]

    def __init__(self, d: dict, curves: dict, bivariate: dict):
        super().__init__(d)
        object.__setattr__(self, "curves", curves)
        object.__setattr__(self, "bivariate", bivariate)

    def to_dataframe(self):
        """The curves as a pandas DataFrame (one row per point)."""
        return _frame(self.curves)


class ReportFigures(Record):
    """The figures of ``kers-opt report seed`` as data: ``figures``, each with name (the
    CLI's file stem), title, x_label, y_label and curves (label, dashed, and the points
    as numpy arrays x and y)."""

    which: str = _Field("Which report: seed.")  # type: ignore[assignment]
    figures: list = _Field("The figures: name, title, x_label, y_label, curves.")  # type: ignore[assignment]

    def figure(self, name: str) -> Record:
        """The figure of that name (the CLI's file stem, e.g. ``"fig26_kp_series"``)."""
        for f in self._d["figures"]:
            if f["name"] == name:
                return Record(f)
        raise KeyError(f"no figure {name!r} (figures: {', '.join(f['name'] for f in self._d['figures'])})")

    def to_dataframe(self):
        """Every point of every curve: figure, curve, x, y."""
        rows = [
            {"figure": f["name"], "curve": c["label"], "x": x, "y": y}
            for f in self._d["figures"]
            for c in f["curves"]
            for x, y in zip(c["x"], c["y"])
        ]
        return _frame(rows)


class LapResult(Record):
    """The KERS over a lap (``kers-opt lap --json``, lap.json): every strategy asked for
    on one race line, the lap without the KERS as the reference.

    ``runs`` hold each strategy's result in SI units (lap_time_s, gain_s, harvested_j,
    deployed_j, slip_loss_j, ledger, binding, zones, trace); the views below give them
    in the units of the CLI's reports: ``summary()`` (s and kJ), ``zone_table`` (the
    columns of lap.csv: a row per zone and strategy, km/h and kJ), ``zones(strategy)``
    and ``trace(strategy)`` (over distance: s_m, speed_kmh, gear, kers_power_kw > 0
    deploying and < 0 harvesting, stored_kj). ``files``: the paths written when
    ``lap(out=...)`` was given, else empty.
    """

    __slots__ = ("zone_table", "traces", "files")
    problem: str = _Field("The problem's name.")  # type: ignore[assignment]
    track: Record = _Field("The race line: name, source, length_m, points, curvature_window_m, x_m, y_m, kappa_1_m.")  # type: ignore[assignment]
    mode: str = _Field("race or qualifying.")  # type: ignore[assignment]
    power_cap_w: float = _Field("The rules' power at the driveline, W.")  # type: ignore[assignment]
    energy_per_lap_j: float = _Field("The rules' energy released per lap, J.")  # type: ignore[assignment]
    no_kers_lap_time_s: float = _Field("The lap without the KERS, s.")  # type: ignore[assignment]
    runs: list = _Field("Each strategy run, in the order reports list them.")  # type: ignore[assignment]
    best_baseline: str | None = _Field("The fastest of fcfb, lbp and ls among those run.")  # type: ignore[assignment]
    optimal_over_best_baseline_s: float | None = _Field("optimal's lap time gain over the best baseline, s.")  # type: ignore[assignment]
    optimal_gap_to_ideal_s: float | None = _Field("ideal's gain less optimal's, s (the gap to the bound).")  # type: ignore[assignment]
    provenance: Record = _Field("The problem's content_hash and overrides.")  # type: ignore[assignment]

    def __init__(self, d: dict, zone_table: dict, traces: dict, files: list):
        super().__init__(d)
        object.__setattr__(self, "zone_table", zone_table)
        object.__setattr__(self, "traces", traces)
        object.__setattr__(self, "files", files)

    @property
    def strategies(self) -> list[str]:
        """The strategies run, in the order reports list them."""
        return [r["strategy"] for r in self._d["runs"]]

    def _known(self, strategy: str) -> None:
        if strategy not in self.strategies:
            raise KeyError(f"{strategy!r} was not run (run: {', '.join(self.strategies)})")

    def run(self, strategy: str) -> Record:
        """The run of ``strategy`` ("optimal", "none", ...) as lap.json holds it (SI)."""
        self._known(strategy)
        return Record(next(r for r in self._d["runs"] if r["strategy"] == strategy))

    def summary(self) -> list[dict]:
        """A row per strategy, as the CLI's text summary: strategy, lap_time_s, gain_s,
        harvested_kj, deployed_kj, slip_loss_kj, lost_kj (slip and spin-down), binding
        (what limits the gain most, e.g. ``"energy-rule"``)."""
        kj = 1e-3
        return [
            {
                "strategy": r["strategy"],
                "lap_time_s": r["lap_time_s"],
                "gain_s": r["gain_s"],
                "harvested_kj": r["harvested_j"] * kj,
                "deployed_kj": r["deployed_j"] * kj,
                "slip_loss_kj": r["slip_loss_j"] * kj,
                "lost_kj": (r["slip_loss_j"] + r["ledger"]["spin_down_j"]) * kj,
                "binding": r["binding"],
            }
            for r in self._d["runs"]
        ]

    def zones(self, strategy: str) -> dict:
        """The rows of lap.csv of one strategy, as columns (zone, kind, s_from_m,
        s_to_m, entry_speed_kmh, exit_speed_kmh, decision, cft_index and cft_ratio (NaN
        when idle or lossless), harvested_kj, deployed_kj, slip_loss_kj, time_gained_s,
        binding)."""
        self._known(strategy)
        rows = [i for i, s in enumerate(self.zone_table["strategy"]) if s == strategy]
        return {
            k: v[rows] if isinstance(v, np.ndarray) else [v[i] for i in rows]
            for k, v in self.zone_table.items()
            if k != "strategy"
        }

    def trace(self, strategy: str) -> dict:
        """The re-simulated lap of ``strategy`` over distance, one entry per track point,
        as numpy arrays: s_m (from the line), speed_kmh, gear, kers_power_kw (at the
        driveline over the segment from here: > 0 deploying, < 0 harvesting), stored_kj
        (the flywheel and both clutch plates)."""
        self._known(strategy)
        return self.traces[strategy]

    def line(self) -> dict:
        """The race line as numpy arrays: x_m, y_m and the smoothed curvature kappa_1_m
        (1/m), one entry per point (for the track map)."""
        t = self._d["track"]
        return {k: np.asarray(t[k], dtype=np.float64) for k in ("x_m", "y_m", "kappa_1_m")}

    def to_dataframe(self):
        """lap.csv as a pandas DataFrame: a row per zone and strategy."""
        return _frame(self.zone_table)
