"""Input shapers: impulse sequences that cancel the residual vibration of a mode.

Each shaper is a small pure function ``(omega, zeta, **options) -> (A, T)`` in the table
``SHAPERS``: ``omega`` the natural frequency (rad/s), ``zeta`` the damping ratio, ``A`` the
impulse amplitudes (summing to 1), ``T`` their times (s, the first at 0).  With the damped
period ``Td = 2 pi / (omega sqrt(1 - zeta^2))`` and ``K = exp(-zeta pi / sqrt(1 - zeta^2))``:

    ZV   A = [1, K] / (1 + K)                    T = [0, Td/2]
    ZVD  A = [1, 2K, K^2] / (1 + K)^2            T = [0, Td/2, Td]
    EI   A = [(1+V)/4, (1-V)/2, (1+V)/4]         T = [0, Td/2, Td]     (zeta = 0; V = Vtol)
    NZV  A = [1, -1, 1]                          T = [0, Td/6, Td/3]   (zeta = 0)
    EI2  A = [a, 1/2 - a, 1/2 - a, a]             T = [0, Td/2, Td, 3Td/2]   (zeta = 0)
         a = (3 X^2 + 2 X + 3 V^2) / (16 X),  X = (V^2 (sqrt(1 - V^2) + 1))^(1/3)
    EI3  A = [a, b, 1 - 2 (a + b), b, a]         T = [0, Td/2, Td, 3Td/2, 2Td]  (zeta = 0)
         a = (1 + 3 V + 2 sqrt(2 V (V + 1))) / 16,  b = (1 - V) / 4

NZV is Singhose's unity-magnitude negative ZV shaper (Singhose, Seering & Singer 1997,
the 2023 paper's ref. [28]).  EI2 and EI3 are Singhose's two- and three-hump
extra-insensitive shapers (Singhose, Porter, Tuttle & Singer 1997, "Vibration reduction
using multi-hump input shapers"): with the half period theta = pi omega' / omega at a
frequency omega', EI2's V = |c (8 a c^2 + 1 - 8 a)|, c = cos(theta / 2), is zero at
omega and has two humps of height V; EI3's V = |2 a (2 c^2 - 1) + 2 b c + 1 - 2 a - 2 b|,
c = cos theta, has a hump of height V at omega and two more around it.  With damping, EI,
EI2, EI3 and NZV have no closed form: their times (NZV) or amplitudes and times (the EIs)
are solved from the defining conditions, starting from the undamped values (NZV: zero
vibration at omega; EI: vibration Vtol with zero slope at omega and zero vibration at two
frequencies around it; EI2, EI3: ``_multi_hump``).  The percentage residual vibration of
a sequence for a mode (omega, zeta) is

    V(omega, zeta) = exp(-zeta omega t_n) |sum_i A_i exp(zeta omega t_i) exp(j omega_d t_i)|

(``residual_vibration``), 1 for a single unit impulse.  Several modes are handled by one
shaper per mode, cascaded (the convolution of the sequences, ``cascade``), with the impulse
times of every shaper rounded to the sample period first (``design``).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import fsolve

from ..errors import InputError, check_number


def _damped(omega, zeta):
    wd = omega * math.sqrt(1.0 - zeta**2)
    return 2.0 * math.pi / wd, math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))


def residual_vibration(A, T, omega, zeta=0.0):
    """Residual vibration V of the impulse sequence (A, T) for a mode (omega, zeta),
    relative to a single unit impulse (see the module docstring).  ``omega`` may be an
    array."""
    A, T = np.asarray(A, float), np.asarray(T, float)
    w = np.atleast_1d(np.asarray(omega, float))[:, None]
    wd = w * math.sqrt(1.0 - zeta**2)
    z = np.sum(A * np.exp(zeta * w * T) * np.exp(1j * wd * T), axis=1)
    out = np.exp(-zeta * w[:, 0] * T[-1]) * np.abs(z)
    return out if np.ndim(omega) else float(out[0])


def zv(omega, zeta=0.0):
    """Zero-vibration shaper: A = [1, K]/(1+K) at T = [0, Td/2]."""
    Td, K = _damped(omega, zeta)
    return np.array([1.0, K]) / (1.0 + K), np.array([0.0, Td / 2])


def zvd(omega, zeta=0.0):
    """Zero-vibration-derivative shaper: A = [1, 2K, K^2]/(1+K)^2 at [0, Td/2, Td]."""
    Td, K = _damped(omega, zeta)
    return np.array([1.0, 2 * K, K * K]) / (1.0 + K) ** 2, np.array([0.0, Td / 2, Td])


def _complex_residual(A, T, omega, zeta):
    wd = omega * math.sqrt(1.0 - zeta**2)
    return np.sum(A * np.exp(zeta * omega * T + 1j * wd * T))


def ei(omega, zeta=0.0, vtol=0.05):
    """Extra-insensitive shaper with vibration tolerance ``vtol`` (default 5 %):
    A = [(1+V)/4, (1-V)/2, (1+V)/4] at [0, Td/2, Td] undamped.  With damping, Singhose's
    conditions are solved: V(omega) = vtol, dV/domega(omega) = 0 and zero vibration at two
    frequencies omega_1 < omega < omega_2 (6 equations for A1, A2, t2, t3, omega_1,
    omega_2; A3 = 1 - A1 - A2), from the undamped solution."""
    vtol = check_number("vtol", vtol, positive=True)
    if vtol >= 1:
        raise InputError("vtol", f"must be < 1 (a fraction of the unshaped vibration), got {vtol}")
    Td, _ = _damped(omega, zeta)
    A0 = np.array([(1 + vtol) / 4, (1 - vtol) / 2, (1 + vtol) / 4])
    T0 = np.array([0.0, Td / 2, Td])
    if zeta == 0.0:
        return A0, T0
    r = math.acos(-(1 - vtol) / (1 + vtol)) / math.pi  # undamped zeros at r, 2 - r
    h = 1e-6 * omega

    def unpack(z):
        return np.array([z[0], z[1], 1.0 - z[0] - z[1]]), np.array([0.0, z[2], z[3]])

    def eqs(z, zt):
        A, T = unpack(z)
        v0 = residual_vibration(A, T, omega, zt)
        dv = (residual_vibration(A, T, omega + h, zt)
              - residual_vibration(A, T, omega - h, zt)) / (2 * h)
        c1 = _complex_residual(A, T, z[4] * omega, zt)
        c2 = _complex_residual(A, T, z[5] * omega, zt)
        return [v0 - vtol, dv * omega, c1.real, c1.imag, c2.real, c2.imag]

    z = np.array([A0[0], A0[1], T0[1], T0[2], r, 2 - r])
    # continuation in zeta from the undamped solution, steps of at most 0.02
    for zt in np.linspace(0.0, zeta, int(math.ceil(zeta / 0.02)) + 1)[1:]:
        z, _, ok, msg = fsolve(eqs, z, args=(zt,), full_output=True, xtol=1e-13)
        A, T = unpack(z)
        if np.max(np.abs(eqs(z, zt))) > 1e-9 or not 0 < T[1] < T[2]:
            raise InputError("zeta", f"EI shaper: no solution for zeta={zeta}: {msg}")
    return A, T


def nzv(omega, zeta=0.0):
    """Unity-magnitude negative ZV shaper (the 2023 paper's NZV): A = [1, -1, 1] at
    [0, Td/6, Td/3] undamped; with damping the times t2, t3 solve V(omega) = 0."""
    Td, _ = _damped(omega, zeta)
    A = np.array([1.0, -1.0, 1.0])
    T0 = np.array([0.0, Td / 6, Td / 3])
    if zeta == 0.0:
        return A, T0
    wd = 2 * math.pi / Td

    def eqs(t):
        z = 1 - np.exp(zeta * omega * t[0] + 1j * wd * t[0]) \
            + np.exp(zeta * omega * t[1] + 1j * wd * t[1])
        return [z.real, z.imag]

    t, _, ok, msg = fsolve(eqs, T0[1:], full_output=True, xtol=1e-13)
    if np.max(np.abs(eqs(t))) > 1e-9 or not 0 < t[0] < t[1]:
        raise InputError("zeta", f"NZV shaper: no solution for zeta={zeta}: {msg}")
    return A, np.array([0.0, t[0], t[1]])


def _undamped_ei2(vtol):
    """Amplitudes, (hump, zero) frequency ratios of the undamped two-hump EI."""
    X = (vtol**2 * (math.sqrt(1 - vtol**2) + 1)) ** (1 / 3)
    a = (3 * X * X + 2 * X + 3 * vtol**2) / (16 * X)
    c_hump = math.sqrt((8 * a - 1) / (24 * a))   # dV/dc = 0
    c_zero = math.sqrt((8 * a - 1) / (8 * a))    # V = 0 besides c = 0
    r = lambda c: 2 * math.acos(c) / math.pi  # noqa: E731  (theta/2 = acos c, r = theta/pi)
    return (np.array([a, 0.5 - a, 0.5 - a, a]), [r(c_hump), 2 - r(c_hump)],
            [r(c_zero), 1.0, 2 - r(c_zero)])


def _undamped_ei3(vtol):
    """Amplitudes, (hump, zero) frequency ratios of the undamped three-hump EI."""
    a = (1 + 3 * vtol + 2 * math.sqrt(2 * vtol * (vtol + 1))) / 16
    b = (1 - vtol) / 4
    A = np.array([a, b, 1 - 2 * (a + b), b, a])
    r = lambda c: math.acos(c) / math.pi  # noqa: E731  (theta = acos c)
    c_hump = -b / (4 * a)                   # the inner minimum of V(c), V = -vtol there
    disc = math.sqrt(4 * b * b - 16 * a * (A[2] - 2 * a))
    zeros = [(-2 * b - disc) / (8 * a), (-2 * b + disc) / (8 * a)]
    return (A, [r(c_hump), 1.0, 2 - r(c_hump)],
            sorted([r(zeros[0]), r(zeros[1]), 2 - r(zeros[0]), 2 - r(zeros[1])]))


def _multi_hump(name, undamped, omega, zeta, vtol):
    """The multi-hump EI shaper ``name`` of n impulses.  Undamped: the closed form
    ``undamped(vtol)`` at times k Td / 2.  Damped: the n - 1 free amplitudes (the last is
    1 minus their sum), the n - 1 free times and the frequencies of the humps and zeros
    other than omega solve V = vtol and dV/domega = 0 at every hump, and the complex
    residual sum_i A_i exp(zeta w t_i) exp(j w sqrt(1 - zeta^2) t_i) = 0 at every zero
    (as many equations as unknowns), by continuation in zeta from the undamped values."""
    vtol = check_number("vtol", vtol, positive=True)
    if vtol >= 1:
        raise InputError("vtol", f"must be < 1 (a fraction of the unshaped vibration), got {vtol}")
    A0, humps, zeros = undamped(vtol)
    n = len(A0)
    Td, _ = _damped(omega, zeta)
    T0 = np.arange(n) * Td / 2
    if zeta == 0.0:
        return A0, T0
    free_h = [r for r in humps if r != 1.0]
    free_z = [r for r in zeros if r != 1.0]
    fixed_h, fixed_z = len(humps) > len(free_h), len(zeros) > len(free_z)
    h = 1e-6 * omega

    def unpack(z):
        A = np.append(z[:n - 1], 1.0 - np.sum(z[:n - 1]))
        T = np.append(0.0, z[n - 1:2 * n - 2])
        rh = list(z[2 * n - 2:2 * n - 2 + len(free_h)]) + ([1.0] if fixed_h else [])
        rz = list(z[2 * n - 2 + len(free_h):]) + ([1.0] if fixed_z else [])
        return A, T, rh, rz

    def eqs(z, zt):
        A, T, rh, rz = unpack(z)
        out = []
        for r in rh:
            w = r * omega
            dv = (residual_vibration(A, T, w + h, zt) - residual_vibration(A, T, w - h, zt))
            out += [residual_vibration(A, T, w, zt) - vtol, dv / (2 * h) * omega]
        for r in rz:
            c = _complex_residual(A, T, r * omega, zt)
            out += [c.real, c.imag]
        return out

    z = np.concatenate([A0[:-1], T0[1:], free_h, free_z])
    # continuation in zeta from the undamped solution, steps of at most 0.01
    for zt in np.linspace(0.0, zeta, int(math.ceil(zeta / 0.01)) + 1)[1:]:
        z, _, ok, msg = fsolve(eqs, z, args=(zt,), full_output=True, xtol=1e-13)
        A, T, _, _ = unpack(z)
        if np.max(np.abs(eqs(z, zt))) > 1e-9 or np.any(np.diff(T) <= 0) or np.any(A <= 0):
            raise InputError("zeta", f"{name} shaper: no solution for zeta={zeta}: {msg}")
    return unpack(z)[:2]


def ei2(omega, zeta=0.0, vtol=0.05):
    """Two-hump extra-insensitive shaper (module docstring): zero vibration at omega, two
    humps of height ``vtol`` around it, 4 impulses over 1.5 Td."""
    return _multi_hump("EI2", _undamped_ei2, omega, zeta, vtol)


def ei3(omega, zeta=0.0, vtol=0.05):
    """Three-hump extra-insensitive shaper (module docstring): humps of height ``vtol``
    at omega and around it, 5 impulses over 2 Td."""
    return _multi_hump("EI3", _undamped_ei3, omega, zeta, vtol)


SHAPERS = {"ZV": zv, "ZVD": zvd, "EI": ei, "NZV": nzv, "EI2": ei2, "EI3": ei3}


def shaper(name, omega, zeta=0.0, **options):
    """The impulse sequence (A, T) of shaper ``name`` for one mode (checked inputs)."""
    key = str(name).upper()
    if key not in SHAPERS:
        raise InputError("shaper", f"unknown shaper {name!r}; known: {', '.join(SHAPERS)}")
    omega = check_number("omega", omega, positive=True, what="natural frequency, rad/s")
    zeta = check_number("zeta", zeta, nonnegative=True, what="damping ratio")
    if zeta >= 1:
        raise InputError("zeta", f"must be < 1 (an underdamped mode), got {zeta}")
    return SHAPERS[key](omega, zeta, **options)


def round_times(T, sample_period):
    """Impulse times rounded to the nearest multiple of ``sample_period``."""
    ts = check_number("sample_period", sample_period, positive=True)
    return np.round(np.asarray(T, float) / ts) * ts


def cascade(*sequences):
    """Convolution of impulse sequences: every pair of impulses (A_i, T_i), (B_j, U_j)
    gives A_i B_j at T_i + U_j; impulses at equal times (to 1e-12 s) are merged."""
    A, T = np.array([1.0]), np.array([0.0])
    for B, U in sequences:
        A = np.outer(A, B).ravel()
        T = np.add.outer(T, U).ravel()
    order = np.argsort(T, kind="stable")
    A, T = A[order], T[order]
    keepA, keepT = [A[0]], [T[0]]
    for a, t in zip(A[1:], T[1:]):
        if abs(t - keepT[-1]) < 1e-12:
            keepA[-1] += a
        else:
            keepA.append(a)
            keepT.append(t)
    return np.array(keepA), np.array(keepT)


def design(name, modes, sample_period=None, **options):
    """Multi-mode shaper: one ``name`` shaper per mode in ``modes`` ((omega, zeta) pairs),
    each with its times rounded to ``sample_period`` (if given), cascaded."""
    modes = list(modes)
    if not modes:
        raise InputError("modes", "at least one mode (omega, zeta) is needed")
    seqs = []
    for omega, zeta in modes:
        A, T = shaper(name, omega, zeta, **options)
        if sample_period is not None:
            T = round_times(T, sample_period)
        seqs.append((A, T))
    return cascade(*seqs)
