"""The two- and three-hump EI shapers (``shapers.ei2``, ``ei3``), checked on the numeric
residual-vibration curve: the humps at exactly Vtol with zero slope, zero vibration at the
zeros, amplitudes summing to 1, and the 5 % bands measured (not remembered)."""
import math

import numpy as np
import pytest

from robust_traj.errors import InputError
from robust_traj.shaping.shapers import residual_vibration, shaper

W = 2 * math.pi  # 1 Hz


def curve(name, zeta=0.0, vtol=0.05, lo=0.02, hi=1.98, n=196001):
    A, T = shaper(name, W, zeta, **({"vtol": vtol} if name.startswith("EI") else {}))
    r = np.linspace(lo, hi, n)
    return r, residual_vibration(A, T, W * r, zeta)


def extrema(r, v):
    """Frequency ratios of the interior local maxima and (near-)zero minima of V."""
    i = np.arange(1, len(v) - 1)
    mx = i[(v[i] >= v[i - 1]) & (v[i] > v[i + 1])]
    mn = i[(v[i] <= v[i - 1]) & (v[i] < v[i + 1])]
    return r[mx], r[mn]


def refine(A, T, w0, zeta, maximum):
    """The extremum of V near w0 (golden section on +-1 %)."""
    from scipy.optimize import minimize_scalar
    s = -1.0 if maximum else 1.0
    res = minimize_scalar(lambda w: s * residual_vibration(A, T, w, zeta),
                          bounds=(0.99 * w0, 1.01 * w0), method="bounded",
                          options={"xatol": 1e-12})
    return res.x


@pytest.mark.parametrize("name,humps,zeros", [("EI2", 2, 3), ("EI3", 3, 4)])
@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2])
@pytest.mark.parametrize("vtol", [0.05, 0.1])
def test_humps_at_vtol_with_zero_slope_and_zeros(name, humps, zeros, zeta, vtol):
    A, T = shaper(name, W, zeta, vtol=vtol)
    assert A.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(A > 0) and T[0] == 0 and np.all(np.diff(T) > 0)
    r, v = curve(name, zeta, vtol, hi=3.0, n=300001)
    mx, mn = extrema(r, v)
    h = 1e-6 * W
    at_vtol, zero = [], []
    for w in W * mx:
        w = refine(A, T, w, zeta, True)
        if abs(residual_vibration(A, T, w, zeta) - vtol) < 1e-8:
            at_vtol.append(w)
            slope = (residual_vibration(A, T, w + h, zeta)
                     - residual_vibration(A, T, w - h, zeta))
            assert abs(slope / (2 * h) * W) < 1e-5
    for w in W * mn:
        w = refine(A, T, w, zeta, False)
        if residual_vibration(A, T, w, zeta) < 1e-7:
            zero.append(w)
    # the first humps and zeros above 0 (beyond them the curve repeats, near 2 omega)
    assert len(at_vtol) >= humps and len(zero) >= zeros
    at_vtol, zero = at_vtol[:humps], zero[:zeros]
    assert zero[0] < at_vtol[0] < at_vtol[-1] < zero[-1]
    # between the outermost zeros V never exceeds the tolerance
    inside = (r >= zero[0] / W) & (r <= zero[-1] / W)
    assert np.max(v[inside]) <= vtol + 1e-9
    if zeta == 0.0:  # undamped: the humps and zeros are symmetric about omega
        assert np.allclose(np.add(at_vtol, at_vtol[::-1]) / 2, W, atol=1e-6)
        assert np.allclose(np.add(zero, zero[::-1]) / 2, W, atol=1e-6)


def test_undamped_closed_forms():
    """Singhose's closed forms: impulses at 0, T/2, T, 3T/2 (EI2) and 0 ... 2T (EI3);
    EI2 is zero at the design frequency, EI3 is Vtol there; both symmetric."""
    A, T = shaper("EI2", W)
    assert np.allclose(T, [0, 0.5, 1.0, 1.5]) and np.allclose(A, A[::-1])
    assert residual_vibration(A, T, W) < 1e-12
    assert A[0] == pytest.approx(0.15980, abs=1e-5)
    A, T = shaper("EI3", W)
    assert np.allclose(T, [0, 0.5, 1.0, 1.5, 2.0]) and np.allclose(A, A[::-1])
    assert residual_vibration(A, T, W) == pytest.approx(0.05, abs=1e-12)
    assert A[1] == pytest.approx(0.2375, abs=1e-12)


def band(name):
    """(low, high) frequency ratios of the contiguous V <= 5 % band around 1."""
    r, v = curve(name)
    ok = v <= 0.05 + 1e-12
    lo = hi = int(np.searchsorted(r, 1.0))
    while ok[lo - 1]:
        lo -= 1
    while ok[hi + 1]:
        hi += 1
    return r[lo], r[hi]


def test_five_percent_bands_measured():
    """The 5 % bands from the curve (as a half-width of the design frequency): ZV +-3.2 %,
    ZVD +-14.4 %, EI +-20.0 %, EI2 +-36.2 %, EI3 +-48.2 % (the insensitivities, full widths
    0.064, 0.287, 0.399, 0.725, 0.964, are Singhose's 1997 figures; the +-40 % and +-60 %
    sometimes quoted for the multi-hump shapers are not what V gives)."""
    half = {}
    for name in ("ZV", "ZVD", "EI", "EI2", "EI3"):
        lo, hi = band(name)
        assert 1 - lo == pytest.approx(hi - 1, abs=2e-5)  # symmetric undamped
        half[name] = (hi - lo) / 2
    assert half["ZV"] == pytest.approx(0.0318, abs=2e-4)
    assert half["ZVD"] == pytest.approx(0.1436, abs=2e-4)
    assert half["EI"] == pytest.approx(0.1997, abs=2e-4)
    assert half["EI2"] == pytest.approx(0.3623, abs=2e-4)
    assert half["EI3"] == pytest.approx(0.4819, abs=2e-4)


def test_bad_tolerance():
    for name in ("EI2", "EI3"):
        with pytest.raises(InputError, match="vtol"):
            shaper(name, W, vtol=1.2)
        with pytest.raises(InputError, match="vtol"):
            shaper(name, W, vtol=0.0)
