"""Shared helpers: the CLI binary the results are checked against, and a bit-exact
comparison of two JSON documents."""

from __future__ import annotations

import json
import math
import os
import struct
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


def cli_path() -> Path:
    """kers-opt as built by `cargo build --release` (or `cargo test --release`):
    $KERS_OPT_CLI, else $CARGO_TARGET_DIR/release/kers-opt, else target/release/."""
    if os.environ.get("KERS_OPT_CLI"):
        return Path(os.environ["KERS_OPT_CLI"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    return target / "release" / "kers-opt"


@pytest.fixture(scope="session")
def cli() -> Path:
    p = cli_path()
    if not p.exists():
        pytest.fail(f"{p} not found: build the CLI first (cargo build --release)")
    return p


def run_cli(cli: Path, args: list[str], out: Path) -> tuple[dict, Path]:
    """The CLI's JSON for `args` (written to `out`) and the folder it wrote."""
    r = subprocess.run(
        [str(cli), *args, "--json", "--out", str(out)]
        + (["--quiet"] if args[0] not in ("simulate", "static") else []),
        capture_output=True,
        text=True,
    )
    assert r.returncode in (0, 3), f"kers-opt {' '.join(args)}: {r.returncode}\n{r.stderr}"
    return json.loads(r.stdout), out


def timing_key(path: tuple) -> bool:
    """Durations and rates in a `timing` section: the wall clock's, they differ run to
    run (wall_time_s, solve_time_s, evaluation_s, qp_*_s, simulations_per_s, and the
    closed loop's compute times per sample, *_us, with over_half_period, the samples
    whose compute time passed half the period, and preempted, those that passed it on
    the wall clock only). Counts of work in the same section
    (threads, qp_iterations, samples, ...) are compared."""
    return ("timing" in path and isinstance(path[-1], str)
            and (path[-1].endswith("_s") or path[-1].endswith("_us")
                 or path[-1] in ("over_half_period", "preempted")))


def same(a, b, path=()) -> list[str]:
    """Differences between two parsed JSON documents, floats compared bit for bit (their
    IEEE 754 bytes: 0.0 and -0.0 differ, NaN equals NaN), types exactly, keys in order.
    Timing keys (see `timing_key`) are skipped; returns the skipped paths as
    "skipped:..." entries so that a test can check what was skipped."""
    out: list[str] = []
    where = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)
    if timing_key(path):
        return [f"skipped:{where}"]
    if type(a) is not type(b):
        return [f"{where}: type {type(a).__name__} != {type(b).__name__} ({a!r} vs {b!r})"]
    if isinstance(a, dict):
        if list(a) != list(b):
            return [f"{where}: keys {list(a)} != {list(b)}"]
        for k in a:
            out += same(a[k], b[k], path + (k,))
    elif isinstance(a, list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        for i, (x, y) in enumerate(zip(a, b)):
            out += same(x, y, path + (i,))
    elif isinstance(a, float):
        if struct.pack("<d", a) != struct.pack("<d", b):
            out.append(f"{where}: {a!r} != {b!r}")
    elif a != b:
        out.append(f"{where}: {a!r} != {b!r}")
    return out


def assert_same(a, b) -> list[str]:
    d = same(a, b)
    real = [x for x in d if not x.startswith("skipped:")]
    assert not real, "\n".join(real[:20])
    return [x[len("skipped:"):] for x in d if x.startswith("skipped:")]


def read_csv_columns(path: Path) -> dict[str, list[str]]:
    import csv

    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    return {h: [r[i] for r in body] for i, h in enumerate(header)}


def assert_columns_match_csv(cols: dict, path: Path) -> None:
    """Python's columns equal the CLI's CSV: the same names in order, every number the
    same float64 (the CSV's text parsed by Python, bit for bit), every text the same."""
    import numpy as np

    ref = read_csv_columns(path)
    assert list(cols) == list(ref), f"{path.name}: columns {list(cols)} != {list(ref)}"
    for name, cells in ref.items():
        got = cols[name]
        assert len(got) == len(cells), f"{path.name}:{name}: {len(got)} rows != {len(cells)}"
        if isinstance(got, np.ndarray) and got.dtype == np.float64:
            want = np.array([math.nan if c == "" else float(c) for c in cells])
            assert got.tobytes() == want.tobytes(), f"{path.name}:{name} differs"
        elif isinstance(got, np.ndarray) and got.dtype == np.bool_:
            assert [str(x).lower() for x in got] == cells, f"{path.name}:{name} differs"
        else:
            assert [("" if x is None else x) for x in got] == cells, f"{path.name}:{name} differs"
