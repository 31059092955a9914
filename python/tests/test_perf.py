"""A 10 000-point sweep from Python runs within 10 % of the CLI's time.

Both sides do the same work: the library's run_sweep on the same grid. The CLI's wall
time is its whole process (start-up, the sweep, writing sweep.csv, sweep.json and the
heatmap SVG); Python's is the call (the sweep, the JSON, the rows as numpy columns). The
machine is shared and noisy: each side runs 7 times, interleaved, and the medians are
compared. The sweep's own compute time (timing.wall_time_s in its JSON: the library's
clock around run_sweep) is compared too, with the same bound: it shows that the sweep
itself runs at the same speed inside Python.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import time

import kers_opt as ko

ARGS = ["charge", "--controller", "pi", "--kp", "10:200:100", "--ki", "0.1:100:100:log"]
REPEATS = 7


def _round(cli, tmp_path, tag):
    cli_wall, cli_lib, py_wall, py_lib = [], [], [], []
    for i in range(REPEATS):
        t0 = time.perf_counter()
        r = subprocess.run([str(cli), "sweep", *ARGS, "--json", "--quiet", "--out",
                            str(tmp_path / f"o{tag}-{i}")], capture_output=True, text=True,
                           check=True)
        cli_wall.append(time.perf_counter() - t0)
        cli_lib.append(json.loads(r.stdout)["timing"]["wall_time_s"])
        t0 = time.perf_counter()
        s = ko.sweep("charge", "pi", kp="10:200:100", ki="0.1:100:100:log")
        py_wall.append(time.perf_counter() - t0)
        py_lib.append(s.timing.wall_time_s)
        assert s.points == 10_000 and len(s.rows["cost"]) == 10_000
    return {k: statistics.median(v) for k, v in
            dict(cli_wall=cli_wall, py_wall=py_wall, cli_lib=cli_lib, py_lib=py_lib).items()}


def test_sweep_10000_points_within_10_percent_of_the_cli(cli, tmp_path):
    """Up to three rounds of 7 interleaved runs: a round where another process took a
    core for part of it can miss the bound by chance; a slower Python never meets it."""
    ko.sweep("charge", "pi", kp="10:200:10")  # warm: the rayon pool, the page cache
    rounds = []
    for tag in range(3):
        m = _round(cli, tmp_path, tag)
        rounds.append(m)
        print("sweep 10 000 points, medians of 7 [s]: "
              + ", ".join(f"{k} {v:.4f}" for k, v in m.items()))
        if m["py_wall"] <= 1.10 * m["cli_wall"] and m["py_lib"] <= 1.10 * m["cli_lib"]:
            return
    raise AssertionError(f"Python over 10 % slower than the CLI in every round: {rounds}")
