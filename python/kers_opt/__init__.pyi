# Type stubs of the kers_opt package: the signatures of kers_opt/_api.py and the result
# classes of kers_opt/_results.py (tests/test_api.py checks that they match).
import os
from pathlib import Path
from typing import Any, Iterator, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

Columns = dict[str, Union[npt.NDArray[np.float64], npt.NDArray[np.bool_], list[str | None]]]
ProblemLike = Union[Problem, str, os.PathLike[str]]
Axis = Union[str, Sequence[float], npt.NDArray[Any]]

class KersError(Exception):
    exit_code: int

class KersInputError(KersError, ValueError):
    path: str
    value: int | float | str
    allowed: str
    def __init__(self, message: str, path: str = ..., value: str = ..., allowed: str = ...) -> None: ...

class KersParseError(KersError, ValueError): ...
class KersNumericalError(KersError, RuntimeError): ...
class KersIOError(KersError, OSError): ...
class KersOutputError(KersError): ...

class Problem:
    @classmethod
    def builtin(cls, name: str) -> Problem: ...
    @classmethod
    def from_file(cls, path: Union[str, os.PathLike[str]]) -> Problem: ...
    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Problem: ...
    def with_set(self, key: str, value: Any) -> Problem: ...
    @property
    def name(self) -> str: ...
    @property
    def overrides(self) -> list[str]: ...
    @property
    def origin(self) -> str: ...
    def to_dict(self) -> dict[str, Any]: ...

class Record:
    def __init__(self, d: dict[str, Any]) -> None: ...
    def __getattr__(self, name: str) -> Any: ...
    def __getitem__(self, key: str) -> Any: ...
    def __contains__(self, key: object) -> bool: ...
    def __iter__(self) -> Iterator[str]: ...
    def __len__(self) -> int: ...
    def keys(self) -> list[str]: ...
    def to_dict(self) -> dict[str, Any]: ...

class SimResult(Record):
    trajectory: Columns
    problem: str
    controller: str
    cft_index: int
    tau_k: float
    gear: int
    lockup_time_s: float | None
    end_time_s: float
    end_reason: str
    final_speed_kmh: float
    flywheel_energy_j: float
    slip_loss_j: float
    constraints: Record
    def __init__(self, d: dict[str, Any], trajectory: Columns) -> None: ...
    def to_dataframe(self) -> Any: ...

class Solution(Record):
    converged: bool
    profiles: dict[tuple[int, int], Columns]
    baselines: dict[tuple[int, int], Columns]
    problem: str
    objective_name: str
    objective_unit: str
    sense: str
    best: Record | None
    caveat: str | None
    combinations: list[Record]
    def __init__(self, d: dict[str, Any], converged: bool, profiles: dict[tuple[int, int], Columns], baselines: dict[tuple[int, int], Columns]) -> None: ...
    def profile(self, cft: int | None = None, gear: int | None = None) -> Columns: ...
    def baseline(self, cft: int | None = None, gear: int | None = None) -> Columns: ...
    def to_dataframe(self) -> Any: ...

class TuneResult(Record):
    problem: str
    controller: str
    gains: Record
    cost: float
    objective: float
    feasible: bool
    converged: bool
    gap_to_optimum_rel: float | None
    at_bounds: list[Any]
    def to_dataframe(self) -> Any: ...

class SweepResult(Record):
    rows: Columns
    problem: str
    controller: str
    metric: str
    axes: list[Record]
    points: int
    best: Record | None
    baseline: Record
    timing: Record
    def __init__(self, d: dict[str, Any], rows: Columns) -> None: ...
    def grid(self, column: str = "cost") -> npt.NDArray[Any]: ...
    def axis(self, gain: str) -> npt.NDArray[np.float64]: ...
    def to_dataframe(self) -> Any: ...

class Comparison(Record):
    trajectories: dict[str, Columns]
    problem: str
    cft_index: int
    gear: int
    optimum_status: str
    rows: list[Record]
    def __init__(self, d: dict[str, Any], trajectories: dict[str, Columns]) -> None: ...
    def to_dataframe(self) -> Any: ...

class ParetoFront(Record):
    problem: str
    cft_index: int
    gear: int
    fastest_lockup_s: float
    points: list[Record]
    monotone: bool
    controllers: list[Record]
    def column(self, key: str, of: str = "points") -> npt.NDArray[np.float64]: ...
    def to_dataframe(self) -> Any: ...

class ClosedLoopResult(Record):
    problem: str
    cft_index: int
    gear: int
    sample_ms: float
    scenarios: list[Record]
    controllers: list[Record]
    worst_scenario: int
    timing: Record
    def to_dataframe(self) -> Any: ...

class DesignResult(Record):
    values: npt.NDArray[np.float64]
    problem: str
    run: str
    scoring: Record
    axes: list[Record]
    points: list[Record]
    best: Record | None
    continuation: Record | None
    timing: Record
    def __init__(self, d: dict[str, Any], values: list[float | None]) -> None: ...
    def grid(self) -> npt.NDArray[np.float64]: ...
    def to_dataframe(self) -> Any: ...

class StaticResult(Record):
    curves: Columns
    bivariate: Columns
    mode: str
    preset: str
    gear: int
    feasible_tau_cvt: float
    best_cft_index: int
    best_tau_k: float
    energy_by_cft_j: list[float]
    def __init__(self, d: dict[str, Any], curves: Columns, bivariate: Columns) -> None: ...
    def to_dataframe(self) -> Any: ...

class ReportFigures(Record):
    which: str
    figures: list[Record]
    def figure(self, name: str) -> Record: ...
    def to_dataframe(self) -> Any: ...

class LapResult(Record):
    zone_table: Columns
    traces: dict[str, Columns]
    files: list[Path]
    problem: str
    track: Record
    mode: str
    power_cap_w: float
    energy_per_lap_j: float
    no_kers_lap_time_s: float
    runs: list[Record]
    best_baseline: str | None
    optimal_over_best_baseline_s: float | None
    optimal_gap_to_ideal_s: float | None
    provenance: Record
    def __init__(self, d: dict[str, Any], zone_table: Columns, traces: dict[str, Columns], files: list[Path]) -> None: ...
    @property
    def strategies(self) -> list[str]: ...
    def run(self, strategy: str) -> Record: ...
    def summary(self) -> list[dict[str, Any]]: ...
    def zones(self, strategy: str) -> Columns: ...
    def trace(self, strategy: str) -> Columns: ...
    def line(self) -> dict[str, npt.NDArray[np.float64]]: ...
    def to_dataframe(self) -> Any: ...

def builtins() -> list[tuple[str, str]]: ...
def simulate(
    problem: ProblemLike,
    controller: str | None = None,
    *,
    cft: int | None = None,
    gear: int | None = None,
    formulation: str | None = None,
) -> SimResult: ...
def solve(
    problem: ProblemLike,
    *,
    cft: int | str | None = None,
    gear: int | str | None = None,
    intervals: int | None = None,
) -> Solution: ...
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
) -> TuneResult: ...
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
) -> SweepResult: ...
def compare(problem: ProblemLike, *, cft: int | None = None, gear: int | None = None) -> Comparison: ...
def pareto(
    problem: ProblemLike,
    *,
    points: int = 8,
    cft: int | None = None,
    gear: int | None = None,
) -> ParetoFront: ...
def closed_loop(
    problem: ProblemLike,
    controllers: str | Sequence[str] = "all",
    *,
    scenarios: str | os.PathLike[str] | list[dict[str, Any]] = "robust",
    sample_ms: float = 1.0,
    delay: bool = False,
    seed: int = 1,
    cft: int | None = None,
    gear: int | None = None,
    mpc_on_miss: str = "hold",
) -> ClosedLoopResult: ...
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
) -> DesignResult: ...
def static(mode: str, *, preset: str = "default", gear: int = 7) -> StaticResult: ...
def report(which: str = "seed") -> ReportFigures: ...
def lap(
    problem: ProblemLike = "lap",
    *,
    track: str | os.PathLike[str] | None = None,
    strategy: str | Sequence[str] = "all",
    mode: str | None = None,
    set: dict[str, Any] | list[str] | None = None,
    out: str | os.PathLike[str] | None = None,
    force: bool = False,
    threads: int | None = None,
) -> LapResult: ...
def tracks() -> list[Record]: ...
def track_licence() -> str: ...
