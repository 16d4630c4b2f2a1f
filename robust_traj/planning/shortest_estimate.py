"""The shortest move's grid and its estimate's root (``shortest_move``, step 1): the shortest
duration on the grid that a falling estimate allows, by bracketed secant steps."""
from __future__ import annotations

import math


def on_grid(T, res, up=True) -> float:
    """T on the grid of ``res``, rounded up (or down), free of float noise."""
    k = T / res
    k = math.ceil(k - 1e-9) if up else math.floor(k + 1e-9)
    return round(k * res, 9)


def estimate_bracket(f, T_floor, res):
    """(lo, hi): consecutive grid durations with f(lo) > 0 >= f(hi), f = log(bound
    needed / u_max) falling in T and positive at ``T_floor`` (a duration the rigid bound
    already refuses).  Secant steps in (log T, f) through the two latest points, rounded
    to the grid and kept inside the bracket (the bracket's log-midpoint when a step
    leaves it, or after four steps in a row that halved it less); before any duration is
    allowed the secant extrapolates, at most quadrupling T."""
    lo = on_grid(T_floor, res, up=False)
    f_lo = f(lo) if lo > res else math.inf
    while lo > res and f_lo <= 0:
        lo = on_grid(lo / 2, res, up=False)
        f_lo = f(lo) if lo > res else math.inf
    hi = None
    # the first guess: the bound needed falling as T^-10 (the robust crane's slope
    # between the rigid floor and its root; 5 for the nominal crane)
    T = on_grid(lo * math.exp(min(f_lo / 10, math.log(4))) if math.isfinite(f_lo)
              else 2 * lo, res)
    T = max(T, round(lo + res, 9))
    prev = (lo, f_lo)
    slow = 0
    while True:
        f_T = f(T)
        width = (hi if hi is not None else math.inf) - lo
        if f_T > 0:
            lo = T
        else:
            hi = T
        if hi is not None and hi - lo < 1.5 * res:
            return lo, hi
        slow = slow + 1 if hi is not None and hi - lo > 0.5 * width else 0
        (T1, f1), (T2, f2) = prev, (T, f_T)
        prev = (T, f_T)
        x = math.nan
        if math.isfinite(f1) and f1 != f2:
            x = math.log(T2) - f2 * (math.log(T2) - math.log(T1)) / (f2 - f1)
        if hi is None:  # extrapolate upwards, at most four times T (f is convex in
            # log T: the secant's root lies below f's)
            x = min(x, math.log(4 * T)) if math.isfinite(x) else math.log(2 * T)
            T = max(on_grid(math.exp(x), res), round(lo + res, 9))
            continue
        if not (math.log(lo) <= x <= math.log(hi)) or slow >= 4:
            x, slow = 0.5 * (math.log(lo) + math.log(hi)), 0
        T = round(round(math.exp(x) / res) * res, 9)
        T = round(min(max(T, lo + res), hi - res), 9)
