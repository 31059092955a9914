"""Ctrl-C interrupts a long sweep: KeyboardInterrupt promptly, and the interpreter goes
on (a solve after it works). Runs a child Python, as Ctrl-C reaches the main thread of a
process; SIGINT is what the terminal sends on Ctrl-C."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

CHILD = r"""
import sys, time
import kers_opt as ko
print("ready", flush=True)
t0 = time.perf_counter()
try:
    # 4 000 000 points: about two minutes on 2 cores if nothing stopped it.
    ko.sweep("charge", "pi", kp="10:200:2000", ki="0.1:100:2000:log")
    print("finished", flush=True)
except KeyboardInterrupt:
    print(f"interrupted {time.perf_counter() - t0:.3f}", flush=True)
sol = ko.solve("min-time-charge", cft=3)
print("alive", sol.best.cft_index, flush=True)
"""


def test_ctrl_c_stops_a_long_sweep():
    p = subprocess.Popen([sys.executable, "-c", CHILD], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(1.5)  # the sweep is under way
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    stopped_after = time.perf_counter() - sent
    lines = out.split("\n")
    assert p.returncode == 0, err
    assert lines[0].startswith("interrupted"), out + err
    assert float(lines[0].split()[1]) < 10, lines[0]  # not the whole sweep
    assert "alive 3" in out
    # The interrupt takes effect within the polling interval plus the points in flight.
    assert stopped_after < 5, stopped_after
