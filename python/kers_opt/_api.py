"""Problems and the commands, as Python functions over the kers-opt library.

Every function runs the library functions its CLI command runs, with the same
arguments, so that ``r.to_dict()`` equals ``json.loads`` of ``kers-opt <command> ...
--json`` for the same problem and options (timing fields aside). Nothing is written to
disk, except the results folder ``lap(..., out=DIR)`` is asked to write. Long calls
release the GIL (other Python threads run); Ctrl-C stops a sweep between points, and the
other calls finish first, then raise KeyboardInterrupt.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path
from typing import Any, Sequence, Union

import numpy as np

from . import _native
from ._results import (
    ClosedLoopResult,
    Comparison,
    DesignResult,
    LapResult,
    ParetoFront,
    Record,
    ReportFigures,
    SimResult,
    Solution,
    StaticResult,
    SweepResult,
    TuneResult,
)

__all__ = [
    "Problem",
    "builtins",
    "simulate",
    "solve",
    "tune",
    "sweep",
    "compare",
    "pareto",
    "closed_loop",
    "design",
    "static",
    "report",
    "lap",
    "tracks",
    "track_licence",
]


class Problem:
    """A validated kers-opt problem: parameters, scenario, objective and constraints.

    Make one with :meth:`builtin`, :meth:`from_file` or :meth:`from_dict`, and change
    fields with :meth:`with_set`, which returns a new problem (a Problem never changes,
    and is always valid: every change is checked as a problem file is). The CLI's
    ``PROBLEM`` argument and a Problem are interchangeable: every function also takes a
    built-in name or a file path in its place.

    Example::

        p = Problem.builtin("min-time-charge").with_set("constraints.rate_limit", None)
        p.name                       # 'min-time-charge'
        p.overrides                  # ['constraints.rate_limit=null'], as --set writes it
        p.to_dict()["scenario"]["initial_speed_kmh"]   # 300.0
    """

    __slots__ = ("_native",)

    def __init__(self, native: _native.NativeProblem):
        if not isinstance(native, _native.NativeProblem):
            raise TypeError(
                "make a Problem with Problem.builtin(name), Problem.from_file(path) or "
                f"Problem.from_dict(d), not Problem({native!r})"
            )
        self._native = native

    @classmethod
    def builtin(cls, name: str) -> Problem:
        """The built-in problem ``name`` (see :func:`builtins`): seed-charge,
        seed-discharge, charge, charge-warm, discharge, min-time-charge,
        min-dissipation-charge, max-recovery-charge, min-time-discharge,
        min-dissipation-discharge, max-boost-discharge.

        Raises KersInputError(path="name") for an unknown name."""
        return cls(_native.NativeProblem.builtin(name))

    @classmethod
    def from_file(cls, path: Union[str, os.PathLike]) -> Problem:
        """A problem file (JSON, as ``kers-opt init`` writes; see ``kers-opt schema``).

        Raises KersInputError(path="path") for a missing file, KersParseError for text
        that is not JSON (with line and column), KersInputError with the field's path
        for a bad value (``path="params.mass_kg"``)."""
        return cls(_native.NativeProblem.from_file(os.fspath(path)))

    @classmethod
    def from_dict(cls, d: dict) -> Problem:
        """A problem from a dict shaped as a problem file (``json.load`` of one, or
        ``Problem.to_dict()`` edited). Values: None, bool, int, float (finite), str,
        lists and dicts of them; numpy scalars and arrays count as the numbers and
        lists they hold, at any depth. Raises KersInputError naming the field of a bad
        value."""
        return cls(_native.NativeProblem.from_value(d))

    def with_set(self, key: str, value: Any) -> Problem:
        """A copy with the field at ``key`` set to ``value``: what ``--set KEY=VALUE``
        does on the command line, with the same dotted paths, e.g.
        ``with_set("params.clutch.friction_coefficient", 0.3)``,
        ``with_set("constraints.rate_limit", None)`` (JSON null),
        ``with_set("controller", "pi:50,1")``. ``value`` is any JSON-like value (a dict
        sets a whole section). The problem is validated again; a bad value raises
        KersInputError with the field's path, e.g. ``path="scenario.cft_index"``."""
        return Problem(self._native.with_set(key, value))

    @property
    def name(self) -> str:
        """The problem's name (the CLI's results folder, results/<name>/)."""
        return self._native.name

    @property
    def overrides(self) -> list[str]:
        """The overrides applied, as ``--set KEY=VALUE`` strings, in order."""
        return self._native.overrides

    @property
    def origin(self) -> str:
        """Where the problem came from: "built-in problem 'NAME'", a path, or "a dict"."""
        return self._native.origin

    def to_dict(self) -> dict:
        """The problem as loaded (the preset's parameters merged, the overrides applied),
        shaped as a problem file: ``Problem.from_dict(p.to_dict())`` is the same problem."""
        return json.loads(self._native.file_json())

    def __repr__(self) -> str:
        sets = f", overrides={self.overrides!r}" if self.overrides else ""
        return f"Problem({self.name!r}, origin={self.origin!r}{sets})"


ProblemLike = Union[Problem, str, os.PathLike]


def builtins() -> list[tuple[str, str]]:
    """The built-in problems as (name, one-line description), as ``kers-opt problems``."""
    return list(_native.builtins())


def _problem(p: ProblemLike) -> _native.NativeProblem:
    """PROBLEM as the CLI takes it: a Problem, a built-in name, or a file path (an
    unknown name is refused with the list of built-ins, as the CLI refuses it)."""
    if isinstance(p, Problem):
        return p._native
    if isinstance(p, (str, os.PathLike)):
        return _native.NativeProblem.load(os.fspath(p))
    raise TypeError(f"problem must be a Problem, a built-in name or a path, not {type(p).__name__}")


def _by_combination(tables: list) -> dict:
    return {(j, g): cols for j, g, cols in tables}


def simulate(
    problem: ProblemLike,
    controller: str | None = None,
    *,
    cft: int | None = None,
    gear: int | None = None,
    formulation: str | None = None,
) -> SimResult:
    """Simulate one charge or discharge event with a clutch controller.

    The same run as ``kers-opt simulate PROBLEM [--controller SPEC] [--cft J] [--gear G]
    [--formulation F] --json``: the hybrid simulator (Dormand-Prince 5(4) with located
    events) from the trigger to the end of the event, every constraint of the problem
    judged on the run.

    Args:
        problem: a Problem, a built-in name (``"seed-charge"``) or a problem file path.
        controller: the controller spec: ``p:KP``, ``pi:KP,KI``, ``pid:KP,KI,KD``
            (F_N = K_p s + ..., s the slip in rad/s, F_N in N), ``const:FN`` (N),
            ``p2:KP``, ``p3:KP`` (error s|s|, s^3). Default: the problem's (the report's
            ``p:50``).
        cft: CFT ratio index 0..7 (0 = 1/12); default: the problem's.
        gear: gear 1..7; default: the problem's. Another gear than the scenario's starts
            the event from the same trigger state; a gear past the rev limit there is
            refused (KersInputError).
        formulation: ``"consistent"`` (energy conserved exactly) or ``"seed"`` (the
            report's equations as printed); default: the problem's.

    Returns:
        SimResult: the CLI's summary.json as typed attributes (``lockup_time_s``,
        ``end_time_s``, ``final_speed_kmh``, ``slip_loss_j``, ``constraints``, ...;
        ``to_dict()`` for all), and ``trajectory``: the columns of trajectory.csv as
        numpy arrays (``t_s``, ``speed_kmh``, ``w_cv_rad_s``, ``w_ck_rad_s``,
        ``normal_force_n``, ...). ``to_dataframe()`` gives the trajectory as a DataFrame.

    Raises:
        KersInputError: a bad controller spec, index or gear (``path="controller"``,
        ``"cft"``, ``"gear"``). KersNumericalError: the integrator failed.

    Example::

        r = kers_opt.simulate("seed-charge")              # the report's Figs 20-23 run
        r.lockup_time_s, r.speed_kmh_at_1s                 # (0.6389..., 233.79...)
        t, w = r.trajectory["t_s"], r.trajectory["w_cv_rad_s"]
    """
    d, cols = _native.simulate(_problem(problem), controller, cft, gear, formulation)
    return SimResult(json.loads(d), cols)


def solve(
    problem: ProblemLike,
    *,
    cft: int | str | None = None,
    gear: int | str | None = None,
    intervals: int | None = None,
) -> Solution:
    """Optimal clutch normal-force profile and CFT ratio (and gear).

    The same run as ``kers-opt solve PROBLEM [--cft J|all] [--gear G|all] [--intervals
    N] --json``: two-phase multiple shooting, SQP on clarabel, every (ratio, gear)
    combination in parallel, ranked. A ratio that cannot reach the target is refused
    before any optimisation with the physical bound that rules it out; a gear past the
    rev limit is listed as inadmissible, never ranked.

    Args:
        problem: a Problem with an objective (min-time-charge, min-dissipation-charge,
            max-recovery-charge, min-time-discharge, min-dissipation-discharge,
            max-boost-discharge, or a file with an "objective"), or its name or path.
        cft: CFT ratio index 0..7, or ``"all"``; default: the problem's choices.
        gear: gear 1..7, or ``"all"``; default: the problem's choices.
        intervals: shooting intervals in each phase (slip and locked); default: the
            problem's mesh.

    Returns:
        Solution: ``best`` (cft_index, tau_k, gear, objective, status),
        ``combinations`` (ranked, each with status, objective, lockup_time_s,
        clutch_loss_j, constraints, ...), ``converged`` (False: the best combination
        is not solved, the CLI's exit code 3), ``profile(cft, gear)`` (the optimal
        F_N(t) and states as numpy columns; default the best) and ``baseline(cft,
        gear)`` (the p:50 run on the same combination). ``to_dataframe()``: the ranking.

    Raises:
        KersInputError: a problem without an objective (``path="objective"``), a bad
        ``cft``/``gear``/``intervals``. KersNumericalError: a failed integration.

    Example::

        sol = kers_opt.solve("min-time-charge")
        sol.best.cft_index, sol.best.objective      # (3, 1.4509...)  seconds
        f = sol.profile()                            # numpy columns of the best
        f["t_s"], f["normal_force_n"]
    """
    d, converged, profiles, baselines = _native.solve(_problem(problem), cft, gear, intervals)
    return Solution(json.loads(d), converged, _by_combination(profiles), _by_combination(baselines))


def _refuse(name: str, value, allowed: str):
    from ._errors import KersInputError

    raise KersInputError(f"{name} = {value!r}: {allowed}", name, repr(value), allowed)


def _number(x, name: str, whole: bool = False):
    """``x`` as a float (an int when ``whole``), else a KersInputError naming ``name``."""
    if isinstance(x, (bool, np.bool_, str)):
        _refuse(name, x, "a whole number" if whole else "a number")
    try:
        v = float(x)
    except (TypeError, ValueError):
        _refuse(name, x, "a whole number" if whole else "a number")
    if whole:
        if not v.is_integer():
            _refuse(name, x, "a whole number (N counts the values of the range)")
        return int(v)
    return v


def _bounds_text(bounds: str | dict | None) -> str | None:
    if bounds is None or isinstance(bounds, str):
        return bounds
    if not isinstance(bounds, dict):
        _refuse("bounds", bounds, 'a dict {"kp": (lo, hi), ...} or the text "kp=lo:hi,..."')
    parts = []
    for g, lohi in bounds.items():
        if not isinstance(lohi, (tuple, list)) or len(lohi) != 2:
            _refuse(f"bounds.{g}", lohi, "a pair (lo, hi)")
        lo, hi = (_number(v, f"bounds.{g}") for v in lohi)
        parts.append(f"{g}={lo!r}:{hi!r}")
    return ",".join(parts)


def tune(
    problem: ProblemLike,
    controller: str,
    *,
    method: str = "nelder-mead",
    robust: bool = False,
    metric: str | None = None,
    seed: int = 1,
    max_iterations: int | None = None,
    bounds: str | dict[str, tuple[float, float]] | None = None,
    cft: int | None = None,
    gear: int | None = None,
) -> TuneResult:
    """Tune P, PI or PID gains with argmin against the simulator.

    The same run as ``kers-opt tune PROBLEM --controller C [--method M] [--robust]
    [--metric NAME] [--seed S] [--max-iterations N] [--bounds B] [--cft J] [--gear G]
    --json``. The cost is the problem's objective with its constraints as penalties; a
    problem without an objective (charge, discharge) is tuned on ``metric``. The ratio
    is the optimum's (solved first) unless ``cft``.

    Args:
        problem: a Problem, a built-in name or a problem file path.
        controller: ``"p"``, ``"pi"`` or ``"pid"``.
        method: ``"nelder-mead"`` (bounded log-gains) or ``"pso"`` (particle swarm,
            deterministic for a seed).
        robust: minimise the worst case over mu_d +-20 %, mass +-5 %, v0 +-10 % (27
            scenarios), and report how the nominal tuning fares on the same set.
        metric: for a problem without an objective: objective, event-time (default),
            lockup-time, slip-loss, energy-exchanged, final-speed.
        seed: the PSO seed.
        max_iterations: the solver's iteration limit (default 200 Nelder-Mead, 40 PSO).
        bounds: search bounds, ``"kp=1:5000,ki=0.01:100"`` or ``{"kp": (1, 5000)}``
            (default kp 1..2000, ki 0.01..2000, kd 1e-4..10). A gain that ends on a bound
            is listed in ``at_bounds``: widen it and tune again.
        cft, gear: the ratio index 0..7 and gear 1..7 (default: the optimum's).

    Returns:
        TuneResult: ``gains`` (kp, ki, kd), ``objective``, ``cost``, ``feasible``,
        ``converged``, ``gap_to_optimum_rel``, ``at_bounds``, ``flat_ranges``,
        ``robust_report``, ... (``to_dict()``: the CLI's tune.json).

    Example::

        t = kers_opt.tune("min-time-charge", "pi")
        t.gains.kp, t.gains.ki, t.gap_to_optimum_rel
    """
    d = _native.tune(
        _problem(problem), controller, method, robust, metric, seed, max_iterations,
        _bounds_text(bounds), cft, gear,
    )
    return TuneResult(json.loads(d))


Axis = Union[str, Sequence[float], np.ndarray]


def _shard_text(s: str | tuple[int, int] | None) -> str | None:
    if s is None or isinstance(s, str):
        return s
    if not isinstance(s, (tuple, list)) or len(s) != 2:
        _refuse("shard", s, "(K, N) or the text K/N")
    k, n = (_number(v, "shard", whole=True) for v in s)
    return f"{k}/{n}"


def sweep(
    problem: ProblemLike,
    controller: str,
    kp: Axis,
    ki: Axis | None = None,
    kd: Axis | None = None,
    *,
    metric: str | None = None,
    robust: bool = False,
    shard: str | tuple[int, int] | None = None,
    cft: int | None = None,
    gear: int | None = None,
) -> SweepResult:
    """Evaluate a grid of gains in parallel (every point one simulation).

    The same run as ``kers-opt sweep PROBLEM --controller C --kp A:B:N[:log] [--ki ...]
    [--kd ...] [--metric NAME] [--robust] [--shard K/N] [--cft J] [--gear G] --json``.
    The result does not depend on the number of threads (RAYON_NUM_THREADS). Ctrl-C
    stops a long sweep between points (KeyboardInterrupt; no result).

    Args:
        problem: a Problem, a built-in name or a problem file path.
        controller: ``"p"``, ``"pi"`` or ``"pid"``.
        kp, ki, kd: each gain's values: a list (or 1-D numpy array) of the gains
            themselves, ``[10, 20, 30]``, in that order, each >= 0 and none twice; or the
            range text ``"A:B:N"`` (N evenly spaced values from A to B) or
            ``"A:B:N:log"`` (geometric). Anything else, a tuple among them, is refused.
            A gain without values stays at its start value (K_i = 1, K_d = 0.01). At
            most 10 000 000 points.
        metric: what to rank by (default: the objective, or event-time).
        robust: score each point by its worst case over the robust set of ``tune``
            (27 runs per point).
        shard: part K of N of the grid, ``"K/N"`` or ``(K, N)``.
        cft, gear: the ratio index 0..7 and gear 1..7 (default: the problem's).

    Returns:
        SweepResult: ``best`` (index, gains, value, cost), ``baseline``, ``axes``,
        ``timing`` and ``rows`` (every point: the CLI's sweep.csv columns as numpy
        arrays); ``grid("cost")`` shapes a column as the grid (kp outermost) for a
        heatmap, ``axis("ki")`` gives a gain's values; ``to_dataframe()``.

    Example::

        s = kers_opt.sweep("charge", "pi", kp="10:200:100", ki="0.1:100:100:log")
        s.best.gains.kp, s.best.value          # the best point, event time in s
        plt.pcolormesh(s.axis("kp"), s.axis("ki"), s.grid("value").T)
    """
    d, rows = _native.sweep(
        _problem(problem), controller, kp, ki, kd, metric, robust, _shard_text(shard), cft, gear,
    )
    return SweepResult(json.loads(d), rows)


def compare(
    problem: ProblemLike, *, cft: int | None = None, gear: int | None = None
) -> Comparison:
    """The optimum against the report's baselines and the tuned P, PI, PID.

    The same run as ``kers-opt compare PROBLEM [--cft J] [--gear G] --json``: the OCP
    (on the problem's choices, or cft/gear), then on the optimum's ratio and gear the
    baselines p:10, p:25, p:50, p:100, pi:50,1, const 2.5/5/10 kN, p2:10, p3:10 and P,
    PI, PID tuned by Nelder-Mead on the same objective.

    Args:
        problem: a Problem with an objective, or its name or path.
        cft, gear: the ratio index 0..7 and gear 1..7 (default: the optimum's).

    Returns:
        Comparison: ``rows`` (name, kind, controller, lockup_time_s, time_to_target_s,
        slip_loss_j, objective, gap_to_optimum_rel, constraints, ...), ``optimum_status``
        and ``trajectories`` (each row's run as numpy columns, by row name);
        ``to_dataframe()``: the table.

    Example::

        c = kers_opt.compare("min-time-charge")
        c.to_dataframe()[["name", "objective", "gap_to_optimum_rel"]]
    """
    d, runs = _native.compare(_problem(problem), cft, gear)
    return Comparison(json.loads(d), dict(runs))


def pareto(
    problem: ProblemLike,
    *,
    points: int = 8,
    cft: int | None = None,
    gear: int | None = None,
) -> ParetoFront:
    """The lock-up-time vs slip-loss front, every controller on the same axes.

    The same run as ``kers-opt pareto PROBLEM [--points N] [--cft J] [--gear G]
    --json``. Each point is a min-dissipation solve with lock-up by the deadline, on the
    ratio the problem's optimum chose (or ``cft``; a problem without an objective, such
    as charge, needs ``cft``). The deadlines run from just after the fastest possible
    lock-up to the latest baseline lock-up, plus every controller's own lock-up time.

    Args:
        problem: a Problem, a built-in name or a problem file path.
        points: grid points on the deadline axis, 2 to 200.
        cft, gear: the ratio index 0..7 and gear 1..7.

    Returns:
        ParetoFront: ``points`` (deadline_s, status, lockup_time_s, slip_loss_j, grid),
        ``controllers`` (lockup_time_s, slip_loss_j, above_front_rel), ``monotone``,
        ``fastest_lockup_s``; ``column("slip_loss_j")`` as a numpy array;
        ``to_dataframe()``.

    Example::

        f = kers_opt.pareto("min-time-charge", points=8)
        plt.plot(f.column("lockup_time_s"), f.column("slip_loss_j") / 1e3)
    """
    return ParetoFront(json.loads(_native.pareto(_problem(problem), points, cft, gear)))


def closed_loop(
    problem: ProblemLike,
    controllers: str | Sequence[str] = "all",
    *,
    scenarios: str | os.PathLike | list[dict] = "robust",
    sample_ms: float = 1.0,
    delay: bool = False,
    seed: int = 1,
    cft: int | None = None,
    gear: int | None = None,
    mpc_on_miss: str = "hold",
) -> ClosedLoopResult:
    """Which feedback controller to ship: every controller in the same sampled loop
    against the true plants of a scenario set, judged by the problem's constraints and
    measured against each scenario's clairvoyant optimum.

    The same run as ``kers-opt closed-loop PROBLEM --controller SPEC --scenarios SET
    --sample-ms T [--delay] --seed S [--cft J] [--gear G] --mpc-on-miss POLICY --json``. The plant is the
    simulator with the scenario's true mu_d, mass and trigger speed; the controller keeps
    the nominal model, sees the wheel and flywheel speeds every ``sample_ms`` and holds
    its command until the next sample.

    Args:
        problem: a min-time or min-dissipation Problem, or its name or path.
        controllers: "all", a list of specs, or the specs separated by ";" (as
            ``--controller`` takes them): open-loop, ff+pi, tuned-p, tuned-pi, tuned-pid,
            robust-pi, mpc, mpc+estimator, or a law like "p:50".
        scenarios: "nominal", "robust" (mu_d ±20 %, mass ±5 %, speed ±10 %: 27),
            "robust+noise" (the same with speed-sensor noise), a scenario file's path, or
            the scenarios themselves: a list of dicts with the fields of the file's
            "scenarios" entries (name, friction_factor, mass_factor, speed_factor,
            actuator_time_constant_s, wheel_speed_noise_rad_s, flywheel_speed_noise_rad_s;
            each may be left out), e.g. ``[{"friction_factor": 0.8}, {"mass_factor":
            1.05}]``.
        sample_ms: the sample period, ms (0.01 to 50).
        delay: the command acts one sample late.
        seed: the sensor noise's seed.
        cft, gear: the ratio index and gear (default: the optimum's).
        mpc_on_miss: for mpc and mpc+estimator, a sample whose QP the bounded real-time
            step misses: "hold" the last plan (bounded work; the plan goes stale while
            the misses last) or "solve" it with clarabel (milliseconds for that sample).
            Each controller's ``missed_qp`` counts those samples.

    Returns:
        ClosedLoopResult: ``controllers`` (law, per-scenario results with every
        constraint, mean and worst objective, gaps to the clairvoyant optimum),
        ``scenarios``, ``timing`` (compute time per sample); ``to_dataframe()``: a row per
        controller and scenario.

    Example::

        r = kers_opt.closed_loop("min-dissipation-charge", ["robust-pi", "ff+pi"], cft=3,
                                 scenarios=[{"friction_factor": 0.8}, {"friction_factor": 1.2}])
        [(c.name, c.feasible_scenarios, c.worst_gap_rel) for c in r.controllers]
    """
    d = _native.closed_loop(
        _problem(problem), controllers, scenarios, sample_ms, delay, seed, cft, gear, mpc_on_miss
    )
    return ClosedLoopResult(json.loads(d))


def design(
    problem: ProblemLike,
    vary: dict[str, Axis],
    *,
    run: str = "solve",
    cft: int | str | None = None,
    gear: int | str | None = None,
    controller: str | None = None,
    method: str = "nelder-mead",
    metric: str | None = None,
    shard: str | tuple[int, int] | None = None,
    compare_cold: bool = False,
    strategy: str | None = None,
) -> DesignResult:
    """A design study: one or two problem fields varied over a grid, every point run
    through solve, tune, simulate or a lap (which flywheel, which clutch, which ratios).

    The same run as ``kers-opt design PROBLEM --vary PATH=A:B:N[:log] [--vary ...]
    [--run R] [--cft J] [--gear G] [--controller C] [--method M] [--metric NAME]
    [--strategy S] [--shard K/N] [--compare-cold] --json``. A point's problem is the problem with the
    axes' fields set (its content hash is the single run's with the same ``with_set``);
    solves continue along the first axis from the previous point's optimum.

    Args:
        problem: a Problem (its overrides apply to every point), a built-in name or a
            problem file path.
        vary: one or two problem fields (dotted paths, as ``with_set`` takes them) to
            their values, the first axis first: a list (or 1-D numpy array) of the values
            themselves, in that order, none twice; or the range text ``"A:B:N"`` or
            ``"A:B:N:log"``. E.g. ``{"params.inertia.flywheel_kgm2": [0.02, 0.025, 0.03]}``.
            At most 40 000 points.
        run: ``"solve"`` (the OCP over the ratios), ``"tune"`` (argmin on the gains),
            ``"simulate"`` (one controller) or ``"lap"`` (one strategy's lap of a lap
            problem, scored by its lap time).
        cft, gear: the ratio index 0..7 and gear 1..7 (solve: also ``"all"``; default: the
            problem's choices).
        controller: tune: the family, p, pi or pid (default pi); simulate: the controller
            spec, e.g. ``"p:50"`` (default: the problem's). Not with solve.
        method: tune: ``"nelder-mead"`` or ``"pso"``.
        metric: tune and simulate: what a point is scored by (default: the objective, or
            event-time). Not with solve.
        shard: part K of N of the study, ``"K/N"`` or ``(K, N)`` (whole chains).
        compare_cold: solve: also solve every point from the cold start (twice the work)
            to measure what continuation saved.
        strategy: lap: the strategy each point drives (default ``"optimal"``; ``"none"``,
            ``"fcfb"``, ``"lbp"``, ``"ls"``, ``"ideal"``).

    Returns:
        DesignResult: ``points`` (index, values, content_hash, outcome), ``best``,
        ``axes``, ``scoring``, ``continuation``; ``values`` (each point's headline value
        as a numpy array, NaN where none), ``grid()`` (the values shaped by the axes),
        ``to_dataframe()``. No point solved (or none feasible) is a result with ``best``
        None, not an error (the CLI's exit code 3).

    Raises:
        KersInputError: a bad axis (``path="vary[params.x]"``), a value that makes an
        invalid problem at some point, an option the run does not take.

    Example::

        d = kers_opt.design("min-time-charge", {"params.inertia.flywheel_kgm2": [0.02, 0.025, 0.03]})
        d.grid()                                 # best lock-up-to-full time per J_f, s
        d.best.values, d.best.cft_index
    """
    d, values = _native.design(
        _problem(problem), vary, run, cft, gear, controller, method, metric,
        _shard_text(shard), compare_cold, strategy,
    )
    return DesignResult(json.loads(d), values)


def static(mode: str, *, preset: str = "default", gear: int = 7) -> StaticResult:
    """The engagement as an inelastic collision (report §5, Figs 16-19): how much energy
    each CFT ratio can transfer by the clutch alone, and on which CVT curve.

    The same analysis as ``kers-opt static MODE [--preset P] [--gear G] --json``: a
    discharge from standstill over the initial flywheel speed w_f,0 (0.3 to 1 w_f,max),
    or a charge of a flywheel at rest over the initial vehicle speed v_0 (0 to 360 km/h),
    each for both CVT bounds and every CFT ratio.

    Args:
        mode: ``"charge"`` or ``"discharge"``.
        preset: the parameter preset, ``"default"`` or ``"seed"`` (the report's values).
        gear: the gear 1..7 whose engine inertia the vehicle side includes.

    Returns:
        StaticResult: ``feasible_tau_cvt``, ``best_cft_index``, ``best_tau_k``,
        ``max_recharge_fraction`` (charge) or ``max_speed_gain_kmh`` (discharge),
        ``energy_by_cft_j`` (``to_dict()``: the CLI's JSON without its list of files),
        and the curves as numpy columns (``curves``, ``bivariate``); ``to_dataframe()``.

    Example::

        s = kers_opt.static("charge")
        s.best_cft_index, s.max_recharge_fraction
        c = s.curves; on = (c["tau_cvt"] == s.feasible_tau_cvt) & (c["cft_index"] == s.best_cft_index)
        plt.plot(c["x"][on], c["energy_j"][on] / 1e3)      # kJ over v_0 in km/h
    """
    d, curves, bivariate = _native.static(mode, preset, gear)
    return StaticResult(json.loads(d), curves, bivariate)


def report(which: str = "seed") -> ReportFigures:
    """The design report's comparison figures (report Figs 24-30 and 35-37) re-run on the
    seed preset and formulation, with the minimum-time optimum added where one applies.

    The same runs as ``kers-opt report seed`` (which writes each figure as an SVG named
    after it); here the figures come back as data, to plot or check.

    Args:
        which: ``"seed"``, the only report.

    Returns:
        ReportFigures: ``figures``, each with ``name`` (the CLI's file stem, e.g.
        ``fig26_kp_series``), ``title``, ``x_label``, ``y_label`` and ``curves`` (label,
        dashed, and the points as numpy arrays ``x``, time since the start of the run in
        s, and ``y`` in the unit of ``y_label``); ``figure(name)``; ``to_dataframe()``.

    Example::

        r = kers_opt.report("seed")
        f = r.figure("fig26_kp_series")
        for c in f.curves:
            plt.plot(c.x, c.y, ls="--" if c.dashed else "-", label=c.label)
    """
    figures = [
        {
            "name": name, "title": title, "x_label": x_label, "y_label": y_label,
            "curves": [{"label": lb, "dashed": dashed, "x": x, "y": y} for lb, dashed, x, y in curves],
        }
        for name, title, x_label, y_label, curves in _native.report(which)
    ]
    return ReportFigures({"which": which, "figures": figures})


def _with_sets(p: _native.NativeProblem, sets: dict | list[str] | None) -> _native.NativeProblem:
    """``set``: a dict of field path to value (as ``Problem.with_set``), or a list of
    ``"KEY=VALUE"`` texts read as ``--set`` reads them; applied in order."""
    allowed = 'a dict {"lap.energy_per_lap_j": 300000} or a list of "KEY=VALUE" texts'
    if sets is None:
        return p
    if isinstance(sets, dict):
        for key, value in sets.items():
            if not isinstance(key, str):
                _refuse("set", key, allowed)
            p = p.with_set(key, value)
        return p
    if not isinstance(sets, list):
        _refuse("set", sets, allowed)
    for text in sets:
        if not isinstance(text, str):
            _refuse("set", text, allowed)
        p = p.with_override(text)
    return p


def _path_text(v, name: str, allowed: str) -> str | None:
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, os.PathLike):
        return os.fspath(v)
    _refuse(name, v, allowed)


def lap(
    problem: ProblemLike = "lap",
    *,
    track: str | os.PathLike | None = None,
    strategy: str | Sequence[str] = "all",
    mode: str | None = None,
    set: dict[str, Any] | list[str] | None = None,
    out: str | os.PathLike | None = None,
    force: bool = False,
    threads: int | None = None,
) -> LapResult:
    """What the flywheel KERS is worth over a lap, and how each strategy drives it.

    The same run as ``kers-opt lap PROBLEM [--track NAME|FILE] [--strategy S,...]
    [--mode race|qualifying] [--set KEY=VALUE ...] [--out DIR] --json`` (docs/lap.md):
    the car as a quasi-steady-state point mass on the race line, the flying lap's speed
    profile, every braking zone a possible harvest and every acceleration zone a
    possible deploy under the rules (``constraints.power_cap_w`` at the driveline,
    ``lap.energy_per_lap_j`` released per lap), each strategy re-simulated over the
    lap. The result does not depend on the number of threads.

    Args:
        problem: a lap problem (the built-in ``"lap"``, a file with a ``lap`` section:
            ``kers-opt init my-lap --from lap``), a Problem or a path. An event problem
            is refused (``path="problem"``).
        track: a built-in race line (``monza``, ``spa``, ...: :func:`tracks`) or the path
            of a CSV file of x, y in metres (the TUM racetrack-database format);
            default: the problem's ``lap.track``.
        strategy: ``"all"``, one of ``optimal``, ``none`` (no KERS), ``fcfb`` (first
            come, first boost), ``lbp`` (longest time to the next brake point first),
            ``ls`` (lowest speed first), ``ideal`` (a lossless source: a bound), several
            separated by ``,`` or a list of them.
        mode: ``"race"`` (periodic: the flywheel's state at the line is the same at the
            lap's start and end) or ``"qualifying"`` (a flying lap started with the
            flywheel at ``lap.qualifying_flywheel_fraction``); default: the problem's
            ``lap.mode``. Applied after ``set``, as ``--mode`` is.
        set: problem fields to override, as ``--set``: a dict of dotted path to value
            (``{"lap.energy_per_lap_j": 300000}``) or a list of ``"KEY=VALUE"`` texts.
        out: a results folder to write (lap.json, lap.csv, lap.md and the plots), as
            ``--out`` does; None writes nothing. A non-empty folder kers-opt did not write
            is refused unless ``force``; a folder holding the problem file or the race
            line is always refused.
        force: replace a non-empty ``out`` that kers-opt did not write (its files are
            deleted).
        threads: the worker threads (1 to 1024); default: RAYON_NUM_THREADS, else every
            core.

    Returns:
        LapResult: ``no_kers_lap_time_s``, ``runs`` (per strategy: lap_time_s, gain_s,
        harvested_j, deployed_j, slip_loss_j, ledger, binding, zones, trace),
        ``best_baseline``, ``optimal_over_best_baseline_s``, ``optimal_gap_to_ideal_s``,
        ``track`` (``to_dict()``: the CLI's lap.json); ``summary()`` (a row per strategy in
        s and kJ), ``zone_table`` (lap.csv's columns), ``zones(strategy)``,
        ``trace(strategy)`` (s_m, speed_kmh, gear, kers_power_kw, stored_kj as numpy
        arrays), ``files`` (the paths written when ``out`` is given); ``to_dataframe()``.

    Raises:
        KersInputError: an unknown race line (``path="track"``), a bad strategy or mode
        (``path="strategy"``, ``"mode"``), a bad override (its field, e.g.
        ``path="lap.energy_per_lap_j"``), a refused folder (``path="out"``).

    Example::

        r = kers_opt.lap("lap", strategy=["none", "optimal"])          # Monza, race lap
        r.no_kers_lap_time_s, r.run("optimal").gain_s                  # s
        t = r.trace("optimal")
        plt.plot(t["s_m"], t["speed_kmh"]); plt.plot(t["s_m"], t["kers_power_kw"])
    """
    p = _with_sets(_problem(problem), set)
    track = _path_text(track, "track", "a built-in race line's name or a CSV file's path")
    out = _path_text(out, "out", "a folder's path, or None to write nothing")
    if mode is not None and not isinstance(mode, str):
        _refuse("mode", mode, '"race" or "qualifying"')
    if not isinstance(force, bool):
        _refuse("force", force, "True or False")
    d, zones, traces, files = _native.lap(p, track, strategy, mode, out, force, threads)
    return LapResult(json.loads(d), zones, dict(traces), [Path(f) for f in files])


# The built-in race lines' licence file, shipped inside the package.
_TRACK_LICENCE_FILE = Path(__file__).with_name("tracks") / "LICENSE"


def tracks() -> list[Record]:
    """The built-in race lines, as ``kers-opt problems`` lists them: each a Record with
    ``name`` (as ``track=`` takes it), ``length_m``, ``points``, ``source`` (where the
    line comes from and its licence, as its file states them), ``licence`` (the licence's
    identifier, ``LGPL-3.0``) and ``licence_file`` (the licence's text, shipped in the
    package; :func:`track_licence` returns it).

    Example::

        [(t.name, round(t.length_m)) for t in kers_opt.tracks()]   # [('budapest', 4381), ...]
    """
    out = []
    for name, length_m, points, source in _native.tracks():
        licence = re.search(r"licen[cs]e ([A-Za-z0-9.+-]+)", source)
        out.append(Record({
            "name": name, "length_m": length_m, "points": points, "source": source,
            "licence": licence.group(1).rstrip(".,") if licence else None,
            "licence_file": str(_TRACK_LICENCE_FILE),
        }))
    return out


def track_licence() -> str:
    """The built-in race lines' licence (LGPL-3.0), as ``kers-opt problems --licence``
    prints it; the package carries it as the file ``tracks()[0].licence_file``."""
    return _native.track_licence()
