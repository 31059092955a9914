#!/usr/bin/env python3
"""Compare two kers-opt binaries' `solve --json` on every built-in problem.

    python3 benches/compare_solve.py BASE_BINARY NEW_BINARY [--problem P ...]

Each problem is solved over every combination the CLI offers by default (every CFT
ratio, and every gear for a discharge), once with the default solver settings and once
with clarabel on every QP (`--set solver.active_set_prediction=false`). For each run
the two outputs must agree on:

- the combinations, in the same ranking (a swap is allowed only between combinations
  whose objectives agree to the tolerance), each with the same status and reason, and
  the same best combination;
- each objective to 1e-7 relative, or to 1e-5 relative where the two binaries took a
  different number of SQP iterations (those are listed).

Timing (the `timing` object) is ignored. Exit code 0 when every run agrees, 1 otherwise.
Python standard library only.
"""

import argparse
import json
import subprocess
import sys
import tempfile

PROBLEMS = [
    "min-time-charge",
    "min-dissipation-charge",
    "max-recovery-charge",
    "min-time-discharge",
    "min-dissipation-discharge",
    "max-boost-discharge",
]
VARIANTS = [
    ("default", []),
    ("clarabel-only", ["--set", "solver.active_set_prediction=false"]),
]
TOL = 1e-7
TOL_ITERATIONS_DIFFER = 1e-5


def solve(binary, problem, extra):
    with tempfile.TemporaryDirectory(prefix="kers-compare-") as out:
        cmd = [binary, "solve", problem, "--json", "--quiet", "--out", out + "/run"]
        run = subprocess.run(cmd + extra, capture_output=True, text=True)
    if run.returncode not in (0, 3):
        sys.exit(f"{' '.join(cmd + extra)}: exit code {run.returncode}\n{run.stderr}")
    return json.loads(run.stdout)


def relative(a, b):
    if a is None or b is None:
        return 0.0 if a is None and b is None else float("inf")
    scale = max(abs(a), abs(b))
    return 0.0 if a == b else abs(a - b) / max(scale, 1e-300)


def key(c):
    return (c["cft_index"], c["gear"])


def compare(base, new):
    """Returns (failures, iteration_differences, largest relative objective difference)."""
    failures, iteration_diffs, largest = [], [], 0.0
    base_by_key = {key(c): c for c in base["combinations"]}
    new_by_key = {key(c): c for c in new["combinations"]}
    if set(base_by_key) != set(new_by_key):
        return [f"combinations differ: {sorted(base_by_key)} vs {sorted(new_by_key)}"], [], 0.0
    tol_of = {}
    for k, b in base_by_key.items():
        n = new_by_key[k]
        for field in ("status", "reason"):
            if b[field] != n[field]:
                failures.append(f"{k}: {field} {b[field]!r} vs {n[field]!r}")
        tol = TOL
        if b["iterations"] != n["iterations"]:
            tol = TOL_ITERATIONS_DIFFER
            iteration_diffs.append(f"{k}: {b['iterations']} vs {n['iterations']} iterations")
        tol_of[k] = tol
        r = relative(b["objective"], n["objective"])
        largest = max(largest, r)
        if r > tol:
            failures.append(f"{k}: objective {b['objective']!r} vs {n['objective']!r} (rel {r:.2e} > {tol:.0e})")
    base_rank = {key(c): i for i, c in enumerate(base["combinations"])}
    order = [key(c) for c in new["combinations"]]
    for i, ki in enumerate(order):
        for kj in order[i + 1:]:
            if base_rank[ki] > base_rank[kj]:
                tol = max(tol_of[ki], tol_of[kj])
                oi, oj = new_by_key[ki]["objective"], new_by_key[kj]["objective"]
                if relative(oi, oj) > tol:
                    failures.append(f"ranking: {ki} before {kj} (base has them the other way)")
    bb, nb = base.get("best"), new.get("best")
    if (bb is None) != (nb is None) or (bb and (key(bb), bb["status"]) != (key(nb), nb["status"])):
        tied = bb and nb and relative(bb["objective"], nb["objective"]) <= TOL_ITERATIONS_DIFFER
        if not tied:
            failures.append(f"best: {bb} vs {nb}")
    return failures, iteration_diffs, largest


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("base")
    ap.add_argument("new")
    ap.add_argument("--problem", action="append", help="only this problem (repeatable)")
    args = ap.parse_args()
    ok = True
    for problem in args.problem or PROBLEMS:
        for name, extra in VARIANTS:
            base = solve(args.base, problem, extra)
            new = solve(args.new, problem, extra)
            failures, iteration_diffs, largest = compare(base, new)
            verdict = "ok" if not failures else "DIFFERENT"
            print(f"{problem:26} {name:14} {len(base['combinations']):3} combinations, "
                  f"largest relative objective difference {largest:.1e}: {verdict}")
            for line in iteration_diffs:
                print(f"    iterations differ {line}")
            for line in failures:
                print(f"    {line}")
            ok = ok and not failures
    print("all runs agree" if ok else "some runs differ")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
