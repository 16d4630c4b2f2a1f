"""Per-move sway figures from a stream of samples, as a plant (simulated or real) sees it.

For a move starting at ``t0`` with duration ``T`` and residual window ``W``:
transient peak ``max |s(t)|`` and RMS ``sqrt(mean s^2)`` over samples with
``t0 <= t <= t0 + T``; residual peak ``max |s(t)|`` over ``t0 + T <= t <= t0 + T + W``
(the same conventions as ``verify.sway_peaks``).  Memory is constant: running sums only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EDGE = 1e-9  # s: a sample this close to a boundary counts on both sides of it


@dataclass
class MoveFigures:
    start: float
    duration: float
    window: float
    transient_peak: float
    transient_rms: float
    residual_peak: float
    samples: int


class MoveMonitor:
    """Feed ``add(t, sway)`` in time order; ``finished(t)`` is True once the residual
    window has ended, and then ``figures()`` holds the move's figures."""

    def __init__(self, start: float, duration: float, window: float):
        self.start, self.duration, self.window = float(start), float(duration), float(window)
        self._peak = 0.0
        self._sum2 = 0.0
        self._n_move = 0
        self._residual = 0.0
        self._n_res = 0

    @property
    def end(self) -> float:
        return self.start + self.duration

    @property
    def window_end(self) -> float:
        return self.end + self.window

    def add(self, t: float, sway: float):
        s = abs(float(sway))
        if self.start - EDGE <= t <= self.end + EDGE:
            self._peak = max(self._peak, s)
            self._sum2 += s * s
            self._n_move += 1
        if self.end - EDGE <= t <= self.window_end + EDGE:
            self._residual = max(self._residual, s)
            self._n_res += 1

    def add_many(self, t, sway):
        """``add`` for arrays of samples in time order (vectorised; the same figures up to
        the order of the sum of squares)."""
        t = np.asarray(t, float)
        s = np.abs(np.asarray(sway, float))
        during = (t >= self.start - EDGE) & (t <= self.end + EDGE)
        if during.any():
            self._peak = max(self._peak, float(s[during].max()))
            self._sum2 += float(np.sum(s[during] ** 2))
            self._n_move += int(during.sum())
        after = (t >= self.end - EDGE) & (t <= self.window_end + EDGE)
        if after.any():
            self._residual = max(self._residual, float(s[after].max()))
            self._n_res += int(after.sum())

    def finished(self, t: float) -> bool:
        return t >= self.window_end - EDGE

    def figures(self) -> MoveFigures:
        rms = math.sqrt(self._sum2 / self._n_move) if self._n_move else math.nan
        return MoveFigures(self.start, self.duration, self.window,
                           self._peak if self._n_move else math.nan, rms,
                           self._residual if self._n_res else math.nan,
                           self._n_move + self._n_res)
