"""Long calls release the GIL, so Python threads run while kers_opt computes.

The solves here are single-combination solves (cft=3): an 8-ratio solve already spreads
its ratios over both cores through rayon, so two of them in two threads could not take
the time of one on 2 cores whatever the GIL did. One combination runs on one core.
"""

from __future__ import annotations

import statistics
import threading
import time

import kers_opt as ko

P = ko.Problem.builtin("min-time-charge")
N = 30  # solves per thread: about 0.3 s each way, long enough for the clock


def _solves(n: int, spans: list | None = None) -> None:
    for _ in range(n):
        t0 = time.perf_counter()
        ko.solve(P, cft=3)
        if spans is not None:
            spans.append((t0, time.perf_counter()))


def _overlap(a: list, b: list) -> float:
    """Total time both threads were inside a solve at once."""
    total, j = 0.0, 0
    for s, e in a:
        for s2, e2 in b:
            total += max(0.0, min(e, e2) - max(s, s2))
    return total


def test_two_threads_solve_at_once():
    """The two threads' solves overlap in time. With the GIL held through a solve they
    could not overlap at all (each call would wait for the other to return); the
    measure does not depend on how busy the machine is."""
    ko.solve(P, cft=3)
    a: list = []
    b: list = []
    ts = [threading.Thread(target=_solves, args=(N, s)) for s in (a, b)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    busy = sum(e - s for s, e in a)
    assert _overlap(a, b) > 0.5 * busy, (_overlap(a, b), busy)


def test_a_python_thread_runs_during_a_long_call():
    """A counting thread keeps counting through a sweep of about a second."""
    count = 0
    stop = threading.Event()

    def counter():
        nonlocal count
        while not stop.is_set():
            count += 1
            time.sleep(0.001)

    t = threading.Thread(target=counter)
    t.start()
    time.sleep(0.05)
    before = count
    t0 = time.perf_counter()
    ko.sweep("charge", "pi", kp="10:200:60", ki="0.1:100:60:log")
    took = time.perf_counter() - t0
    during = count - before
    stop.set()
    t.join()
    # About one count per ms of the call if the GIL is free; none if it is held.
    assert during > 0.2 * took * 1000, (during, took)


def test_two_solves_in_two_threads_take_about_the_time_of_one():
    """Wall time of N solves in each of two threads against N solves in one: about 1
    on 2 free cores, 2 if the calls were serialised by the GIL. The machine is shared
    and noisy (other jobs' builds take cores away: measured 1.05 on a quiet machine,
    1.5 to 2.2 while two other builds ran), so each trial measures both ways back to
    back, the best of up to ten trials counts, and the bound is 1.5, halfway between.
    test_two_threads_solve_at_once is the load-independent check of the same thing."""
    ko.solve(P, cft=3)
    ratios = []
    for _ in range(10):
        t0 = time.perf_counter()
        _solves(N)
        one = time.perf_counter() - t0
        ts = [threading.Thread(target=_solves, args=(N,)) for _ in range(2)]
        t0 = time.perf_counter()
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        two = time.perf_counter() - t0
        ratios.append(two / one)
        if two / one < 1.2:
            break
    print(f"two threads / one thread: {[round(r, 2) for r in ratios]} "
          f"(median {statistics.median(ratios):.2f})")
    assert min(ratios) < 1.5, ratios
