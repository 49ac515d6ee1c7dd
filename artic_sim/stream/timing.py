"""What a live stream's blocks cost, and how far behind real time it is, in fixed memory.

A stream of an hour has 360 000 blocks of 10 ms: their times are not kept, each figure is
folded into a :class:`Durations` (count, sum, maximum and a histogram of log-spaced bins,
from which the percentiles are read to a fraction of a per cent).

Backlog. Live audio arrives at real time: block k is complete at (k + 1) x the block length
and its compute can start only then, or when block k - 1 is done, whichever is later. The
work still queued when block k + 1 arrives is then

    backlog_(k+1) = max(0, backlog_k + compute_k - block length)

(Lindley's recursion), computed from the measured compute alone, so a file piped faster
than real time is judged as the live source it stands for. The delay of block k's output
beyond the algorithmic latency is backlog_k + compute_k. :class:`BlockTimes` keeps both
and counts the late blocks (compute over the block length); the session reads
``backlog_s`` to decide when to hold the posture instead of fitting
(``artic_sim.stream.session``, the catch-up rule).
"""

from __future__ import annotations

import math
import time
from typing import Optional

import numpy as np

STAGES = ("features", "network", "fit", "simulation", "outputs")


class Durations:
    """Durations in seconds added one at a time: count, mean, maximum and percentiles.

    The percentiles come from a histogram of ``BINS_PER_DECADE`` log-spaced bins per decade
    from ``LOW_S`` to ``HIGH_S`` (the extremes clipped into the end bins), each read as its
    geometric centre: within half a bin, 0.12 %, of the exact value."""

    LOW_S, HIGH_S, BINS_PER_DECADE = 1e-6, 100.0, 1000

    def __init__(self):
        self.n_bins = int(round(math.log10(self.HIGH_S / self.LOW_S) * self.BINS_PER_DECADE))
        self.counts = np.zeros(self.n_bins, dtype=np.int64)
        self.n, self.sum_s, self.max_s = 0, 0.0, 0.0

    def add(self, seconds: float) -> None:
        s = float(seconds)
        self.n += 1
        self.sum_s += s
        self.max_s = max(self.max_s, s)
        k = int(math.log10(max(s, self.LOW_S) / self.LOW_S) * self.BINS_PER_DECADE)
        self.counts[min(max(k, 0), self.n_bins - 1)] += 1

    def merge(self, other: "Durations") -> None:
        """Add every duration of ``other`` (e.g. the blocks of several streams)."""
        self.counts += other.counts
        self.n += other.n
        self.sum_s += other.sum_s
        self.max_s = max(self.max_s, other.max_s)

    def percentile_s(self, q: float) -> Optional[float]:
        """The q-th percentile (0..100), None before the first duration."""
        if self.n == 0:
            return None
        rank = max(1, int(math.ceil(q / 100.0 * self.n)))
        k = int(np.searchsorted(np.cumsum(self.counts), rank))
        centre = self.LOW_S * 10.0 ** ((k + 0.5) / self.BINS_PER_DECADE)
        return min(centre, self.max_s)

    def summary_ms(self) -> dict:
        """{"mean", "p95", "max"} in ms (None before the first duration)."""
        if self.n == 0:
            return {"mean": None, "p95": None, "max": None}
        return {"mean": 1000.0 * self.sum_s / self.n, "p95": 1000.0 * self.percentile_s(95.0),
                "max": 1000.0 * self.max_s}


class StageClock:
    """One push's stages timed back to back, on both clocks at the same boundaries:
    ``lap(name)`` gives stage ``name`` the wall-clock and this thread's CPU time since the
    previous lap (or the start), into ``wall`` and ``cpu`` ({stage: s}, a stage not lapped
    absent); :meth:`elapsed` is the whole push so far. What :meth:`BlockTimes.add` takes."""

    def __init__(self):
        self.wall: dict = {}
        self.cpu: dict = {}
        self._start = self._last = _now()

    def lap(self, name: str) -> None:
        now = _now()
        self.wall[name], self.cpu[name] = now[0] - self._last[0], now[1] - self._last[1]
        self._last = now

    def elapsed(self) -> tuple[float, float]:
        """(wall-clock s, this thread's CPU s) since the start."""
        now = _now()
        return now[0] - self._start[0], now[1] - self._start[1]


def _now() -> tuple[float, float]:
    """(wall clock, this thread's CPU time) in s: the CPU time leaves out what other processes
    of a shared machine held the CPU for."""
    return time.perf_counter(), time.thread_time()


class BlockTimes:
    """Each pushed block's compute (wall clock and this thread's CPU time: on a shared
    machine the wall clock also counts the time other processes held the CPU), per stage
    (:data:`STAGES`, wall clock in ``stages``, this thread's CPU time in ``cpu_stages``), the
    late blocks, the backlog (see the module) and the blocks whose fit was skipped."""

    def __init__(self, block_s: float):
        self.block_s = float(block_s)
        self.total, self.cpu = Durations(), Durations()
        self.stages = {k: Durations() for k in STAGES}
        self.cpu_stages = {k: Durations() for k in STAGES}
        self.late = 0  # blocks whose compute took longer than the block
        self.held = 0  # blocks whose fit was skipped to catch up
        self.backlog_s = 0.0  # work queued when the next block arrives
        self.max_backlog_s = 0.0
        self.max_delay_s = 0.0  # the largest backlog + compute of one block

    def add(self, total_s: float, cpu_s: float, stages: dict, held: bool = False, blocks: int = 1,
            cpu_stages: Optional[dict] = None) -> None:
        """One push: its compute, CPU time, {stage: s} (a stage it did not run counts 0);
        ``blocks`` > 1: queued blocks taken together (the catch-up rule), each counted
        with an equal share of the push. ``cpu_stages``: {stage: this thread's CPU s}."""
        k = max(1, int(blocks))
        cpu_stages = cpu_stages or {}
        for _ in range(k):
            self.total.add(total_s / k)
            self.cpu.add(cpu_s / k)
            for name, d in self.stages.items():
                d.add(stages.get(name, 0.0) / k)
            for name, d in self.cpu_stages.items():
                d.add(cpu_stages.get(name, 0.0) / k)
            self.late += total_s / k > self.block_s
            self.held += bool(held)
            self.max_delay_s = max(self.max_delay_s, self.backlog_s + total_s / k)
            self.backlog_s = max(0.0, self.backlog_s + total_s / k - self.block_s)
            self.max_backlog_s = max(self.max_backlog_s, self.backlog_s)

    def summary(self) -> dict:
        """The report's ``compute_per_block_ms``."""
        n = self.total.n
        return {"blocks": n, **self.total.summary_ms(), "late_blocks": self.late,
                "late_fraction": self.late / n if n else None,
                "real_time_factor": (self.total.sum_s / n / self.block_s) if n else None,
                "max_backlog_ms": 1000.0 * self.max_backlog_s,
                "max_backlog_blocks": math.ceil(self.max_backlog_s / self.block_s - 1e-9),
                "max_delay_ms": 1000.0 * self.max_delay_s,
                "held_blocks": self.held,
                "cpu": self.cpu.summary_ms(), "stages": {k: d.summary_ms() for k, d in self.stages.items()},
                "cpu_stages": {k: d.summary_ms() for k, d in self.cpu_stages.items()}}
