"""Metrics of a move: of the reference (what the drive is asked for), of the lagged actual
input, of the sway during and after the move, and of the residual energy.

Definitions (over the move [0, tf] unless said otherwise):

    peak x     = max |x(t)|  (sampled on every smooth piece, the maximum refined locally)
    RMS x      = sqrt( 1/(t1 - t0) * integral_{t0}^{t1} x(t)^2 dt )
    reference  : v (acceleration or torque reference) and its jerk v' (not defined when v
                 jumps inside the move, e.g. a shaped harmonic profile: reported as None);
                 the integrals are Gauss-Legendre (8 points) on every smooth piece.
    actual     : the lagged input a (a' = (v - a)/tau), so its jerk is (v - a)/tau exactly.
    transient  : sway s(t) for t in [0, tf];  residual: max |s(t)| for t in [tf, tf + W]
                 (sampled: ``sway.sway_figures``, the RMS the sample mean, as everywhere).
    energy     : E = T + U at tf (joint: U = k (d^2/2 + d^4/4)); in free motion after tf
                 E is constant.

The sampled RMS of the actual input uses the trapezoidal rule on the simulator's uniform
output grid; the sway's is the sample mean of ``sway`` (the plant's, the bags').
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import trapezoid  # np.trapezoid is numpy >= 2 only (Ubuntu 24.04: 1.26)
from scipy.optimize import minimize_scalar

from ..errors import InputError, check_number
from .sway import sway_figures

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


def _pieces_quadrature(fun, pieces):
    """integral of fun over [pieces[0], pieces[-1]], 8-point Gauss-Legendre per piece."""
    a, b = np.asarray(pieces[:-1], float), np.asarray(pieces[1:], float)
    keep = b - a > 1e-12
    a, b = a[keep], b[keep]
    h = (b - a) / 2
    t = (a + b)[:, None] / 2 + h[:, None] * _GL_X[None, :]
    return float(np.sum(h[:, None] * _GL_W[None, :] * fun(t)))


def _pieces_peak(fun, pieces, per_piece=64):
    """max |fun| sampled on every piece, including points 1e-9 inside both ends (the
    one-sided limits at jumps)."""
    a, b = np.asarray(pieces[:-1], float), np.asarray(pieces[1:], float)
    keep = b - a > 1e-12
    a, b = a[keep], b[keep]
    eps = 1e-9 * np.maximum(1.0, np.abs(b))
    s = np.linspace(0.0, 1.0, per_piece)
    t = a[:, None] + s[None, :] * (b - a)[:, None]
    t[:, 0] += eps
    t[:, -1] -= eps
    val = np.abs(fun(t))
    i, j = np.unravel_index(int(np.argmax(val)), val.shape)
    best = float(val[i, j])
    lo, hi = t[i, max(j - 1, 0)], t[i, min(j + 1, per_piece - 1)]
    if hi > lo:  # refine the sampled maximum inside its piece
        res = minimize_scalar(lambda x: -abs(float(fun(np.array([x]))[0])), bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-12 * max(1.0, hi)})
        best = max(best, -float(res.fun))
    return best


def peak_rms_of(fun, pieces):
    """(peak, RMS) of a piecewise-smooth function over [pieces[0], pieces[-1]]."""
    span = pieces[-1] - pieces[0]
    return (_pieces_peak(fun, pieces),
            math.sqrt(_pieces_quadrature(lambda t: fun(t) ** 2, pieces) / span))


def speed_peak(ref) -> float:
    """max |w(t)| of a shaped profile's speed w (its ``velocity``, the reference's
    integral) over its pieces, as ``reference_metrics`` takes the reference's peak."""
    return _pieces_peak(ref.velocity, np.union1d(ref.pieces, ref.breakpoints))


def reference_metrics(ref) -> dict:
    """Peak and RMS of the reference and of its jerk (None when v jumps inside the move).
    For a shaped profile also ``v_rms_conv`` / ``jerk_rms_conv``: the same integral
    averaged over ``tf + Tc`` (Tc the compressed profile's length) instead of tf, i.e.
    the RMS of a full-length discrete convolution of the impulses with the profile; the
    2023 paper's Tables 1 and 3 RMS columns of the shaped rows follow it
    (docs/reproduction.md)."""
    pieces = np.union1d(ref.pieces, ref.breakpoints)
    v_max, v_rms = peak_rms_of(ref.accel, pieces)
    out = {"v_max": v_max, "v_rms": v_rms, "jerk_max": None, "jerk_rms": None}
    if ref.continuous:
        out["jerk_max"], out["jerk_rms"] = peak_rms_of(ref.jerk, pieces)
    tc = getattr(ref, "compressed", None)
    if tc is not None:
        scale = math.sqrt(ref.duration / (ref.duration + tc))
        out["v_rms_conv"] = v_rms * scale
        out["jerk_rms_conv"] = None if out["jerk_rms"] is None else out["jerk_rms"] * scale
    return out


def sampled_peak_rms(t, x):
    """(peak, RMS) of samples x(t) (trapezoidal rule for the RMS)."""
    t, x = np.asarray(t, float), np.asarray(x, float)
    if len(t) < 2:
        raise InputError("samples", "at least two samples are needed")
    return float(np.max(np.abs(x))), \
        math.sqrt(float(trapezoid(x**2, t)) / (t[-1] - t[0]))


def actual_input_metrics(t, a, v, tau, tf) -> dict:
    """Peak/RMS of the lagged actual input ``a`` and of its jerk (v - a)/tau over [0, tf]."""
    t, a, v = (np.asarray(z, float) for z in (t, a, v))
    during = t <= tf + 1e-12
    a_max, a_rms = sampled_peak_rms(t[during], a[during])
    out = {"a_max": a_max, "a_rms": a_rms, "a_jerk_max": None, "a_jerk_rms": None}
    if tau and tau > 0:
        out["a_jerk_max"], out["a_jerk_rms"] = sampled_peak_rms(t[during],
                                                                (v[during] - a[during]) / tau)
    return out


def sway_metrics(t, s, tf, window) -> dict:
    """Transient peak and RMS of the sway ``s`` during [0, tf], residual peak and
    peak-to-peak in [tf, tf + window] (``sway.sway_figures``: the plant's measure)."""
    t, s = np.asarray(t, float), np.asarray(s, float)
    window = check_number("window", window, positive=True)
    if t[-1] < tf + window - 1e-9:
        raise InputError("window", f"the samples end at {t[-1]:g} s, before tf + window = "
                         f"{tf + window:g} s")
    f = sway_figures(t, s, tf, window)
    return {"transient_peak": f.transient_peak, "transient_rms": f.transient_rms,
            "residual_peak": f.residual_peak, "residual_p2p": f.residual_p2p}


def check_window(window, modes) -> float:
    """The residual window must hold at least one period of the slowest mode."""
    window = check_number("residual_window", window, positive=True)
    if modes:
        period = 2 * math.pi / min(w for w, _ in modes)
        if window < period:
            raise InputError("residual_window", f"{window:g} s is shorter than the slowest "
                             f"mode's period {period:.4g} s: its residual peak would be missed")
    return window
