"""The per-move sway figures, from a stream of samples: the one measure used by the plant
(simulated or real), the predictions, the comparisons and the bag analysis alike.

For a move starting at ``t0`` with duration ``T`` and residual window ``W``, over the
samples ``s_k = s(t_k)`` (a sample within ``EDGE`` of a boundary counts on both sides):

    transient peak  max |s_k|                 over t0 <= t_k <= t0 + T
    transient RMS   sqrt((1/N) sum s_k^2)     over the same N samples (the sample mean)
    residual peak   max |s_k|                 over t0 + T <= t_k <= t0 + T + W
    residual p2p    max s_k - min s_k         over the same samples
    settling time   t_settle - (t0 + T), where t_settle is the first sample after the last
                    residual-window sample with |s_k| > ``settle`` (0 when none exceeds;
                    None when the window's last sample still exceeds: not settled)
    max gap         the largest step between consecutive samples of the move and window

Memory is constant: running sums and extrema only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

EDGE = 1e-6  # s: a sample this close to a boundary counts on both sides of it


@dataclass
class MoveFigures:
    start: float
    duration: float
    window: float
    transient_peak: float
    transient_rms: float
    residual_peak: float
    samples: int  # transient + residual samples (one at the move's end counts twice)
    transient_samples: int = 0
    residual_samples: int = 0
    residual_p2p: float = math.nan
    settling_time: float | None = math.nan  # NaN: no ``settle`` threshold given
    max_gap: float = 0.0
    last_time: float | None = None  # the last sample taken


class SwayAccumulator:
    """Feed ``add(t, sway)`` (or ``add_many``) in time order; samples outside the move and
    its window are ignored.  ``finished(t)`` is True once the residual window has ended;
    ``figures()`` gives the figures of what was fed (module docstring)."""

    def __init__(self, start: float, duration: float, window: float,
                 settle: float | None = None):
        self.start, self.duration, self.window = float(start), float(duration), float(window)
        self.settle = None if settle is None else float(settle)
        self._peak = 0.0
        self._sum2 = 0.0
        self._n_move = 0
        self._residual = 0.0
        self._rmin, self._rmax = math.inf, -math.inf
        self._n_res = 0
        self._settled = self.end  # first sample after the last exceedance, None: exceeding
        self._last = None
        self._gap = 0.0

    @property
    def end(self) -> float:
        return self.start + self.duration

    @property
    def window_end(self) -> float:
        return self.end + self.window

    def extend(self, duration: float):
        """The move's duration becomes ``duration`` (a replacement moved its end), its data
        kept: the transient figures then cover the whole spliced move and the residual
        window follows the new end.  ValueError once a residual sample was taken."""
        if self._n_res:
            raise ValueError("the residual window has begun: the move's end is fixed")
        self.duration = float(duration)
        self._settled = self.end

    def add(self, t: float, sway: float):
        t = float(t)
        if t < self.start - EDGE or t > self.window_end + EDGE:
            return
        if self._last is not None:
            self._gap = max(self._gap, t - self._last)
        self._last = t
        s = float(sway)
        a = abs(s)
        if t <= self.end + EDGE:
            if a > self._peak:
                self._peak = a
            self._sum2 += a * a
            self._n_move += 1
        if t >= self.end - EDGE:
            if a > self._residual:
                self._residual = a
            self._rmin, self._rmax = min(self._rmin, s), max(self._rmax, s)
            self._n_res += 1
            if self.settle is not None:
                if a > self.settle:
                    self._settled = None
                elif self._settled is None:
                    self._settled = t

    def add_many(self, t, sway):
        """``add`` for arrays of samples in time order (vectorised; the same figures up to
        the order of the sum of squares)."""
        t = np.asarray(t, float)
        s = np.asarray(sway, float)
        keep = (t >= self.start - EDGE) & (t <= self.window_end + EDGE)
        t, s = t[keep], s[keep]
        if not len(t):
            return
        steps = np.diff(t) if self._last is None else np.diff(np.r_[self._last, t])
        if len(steps):
            self._gap = max(self._gap, float(steps.max()))
        self._last = float(t[-1])
        a = np.abs(s)
        during = t <= self.end + EDGE
        if during.any():
            self._peak = max(self._peak, float(a[during].max()))
            self._sum2 += float(np.sum(a[during] ** 2))
            self._n_move += int(during.sum())
        after = t >= self.end - EDGE
        if after.any():
            self._residual = max(self._residual, float(a[after].max()))
            self._rmin = min(self._rmin, float(s[after].min()))
            self._rmax = max(self._rmax, float(s[after].max()))
            self._n_res += int(after.sum())
            if self.settle is not None:
                over = np.flatnonzero(a[after] > self.settle)
                ta = t[after]
                if len(over):
                    last = over[-1]
                    self._settled = float(ta[last + 1]) if last + 1 < len(ta) else None
                elif self._settled is None:
                    self._settled = float(ta[0])

    def finished(self, t: float) -> bool:
        return t >= self.window_end - EDGE

    def figures(self) -> MoveFigures:
        n, nr = self._n_move, self._n_res
        if self.settle is None:
            settling = math.nan
        else:
            settling = None if not nr or self._settled is None else self._settled - self.end
        return MoveFigures(
            self.start, self.duration, self.window,
            self._peak if n else math.nan,
            math.sqrt(self._sum2 / n) if n else math.nan,
            self._residual if nr else math.nan, n + nr, n, nr,
            self._rmax - self._rmin if nr else math.nan, settling, self._gap, self._last)


def sway_figures(t, s, duration: float, window: float, start: float = 0.0,
                 settle: float | None = None) -> MoveFigures:
    """The figures of sampled sway ``s(t)`` of a move of ``duration`` from ``start``."""
    acc = SwayAccumulator(start, duration, window, settle)
    acc.add_many(t, s)
    return acc.figures()
