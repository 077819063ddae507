"""One way to time a call for every benchmark: a warm-up (Warp compiles on first use), then repetitions until at
least `min_seconds` and 3 calls have passed, each followed by a device synchronisation."""

from __future__ import annotations

import time

import warp as wp


def seconds_per_call(fn, min_seconds: float) -> float:
    fn()
    wp.synchronize()
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        wp.synchronize()
        elapsed = time.perf_counter() - start
        if elapsed >= min_seconds and calls >= 3:
            return elapsed / calls
