"""A parameter identified from a recorded run (``robust-traj identify``): the modes of the
residual windows and the parameter value that explains them, with an uncertainty, and the
``--robust-range`` that covers it.  ROS-free (rosbags, numpy, scipy).

1. **The residual windows.**  The bag's moves are found as ``analyze-bag`` finds them
   (``bags.analysis``: one per MoveSummary of an executed move, else from the cart's motion
   matched to the plans).  A move's residual window runs from its end (plus ``SKIP``, ten
   drive time constants, so that the drive's lag has died out) to the end of its residual
   window (the summary's, the plan's or ``window``).  The cart is at rest there: the sway
   is the plant's free vibration, a sum of damped sinusoids, one per vibration mode of the
   linearised model (``models.modes``; the crane's two).  The signal is the Sway topic's
   measure (``sway``, default the summaries'/plans'): at small angles it is a linear
   combination of the unactuated coordinates, so it holds every mode they hold.
2. **The modes of each window**: ``bags.sinusoids.fit_damped_sinusoids`` (matrix pencil,
   then nonlinear least squares, standard errors from the covariance), with ``K`` the
   number of the model's modes (``modes``: the lowest ``K``) and an offset.  A plant whose
   modes depend on where it is (the hoist's cable length: ``plant.position_dependent``)
   is linearised at rest at ``position``, default the scenario's goal, where its residual
   windows are (the cable's length is fixed in them; a move's transient is never fitted).
   A model that knows how its frequency moves with the amplitude (the joint's hardening
   spring, ``Plant.frequency_shift``: Duffing's ``3/8 A^2``) has each fitted frequency
   divided by ``1 + shift`` at the mode's RMS amplitude over the window before step 3.  A window
   whose peak is below ``min_peak`` (default ``MIN_PEAK``, 0.05 mm or mrad) holds too
   little motion and is skipped (a robust move leaves micrometres); so is a window whose
   fit fails (too few samples, fewer modes than ``K``).  No usable window: refused.
3. **The parameter**: the value ``p`` of ``parameter`` (the others at the scenario's
   values, ``set_values`` over them) whose linearised natural frequencies ``omega_k(p)``
   match the fitted ones: weighted least squares over every mode ``k`` of every usable
   window ``w``,

       min_p  sum_{w,k} ((omega_k(p) - omega_wk) / sigma_wk)^2,

   within the parameter's physical range (``scipy.optimize.least_squares``;
   ``d omega / d p`` by central differences), with ``sigma_wk`` the fit's standard error
   and a floor ``FREQUENCY_FLOOR omega_wk`` added in quadrature: the fitted frequencies
   are the nonlinear plant's at the recorded amplitude, the model's are linearised, and
   they differ by the amplitude's effect (a pendulum's frequency falls by ``theta^2 / 16``
   of itself: 3e-6 at 7 mm of sway on the crane's 0.95 m; the floor, 2e-5, holds up to
   about 2 cm); without it noise-free data would claim a precision the model lacks.
   The estimate's standard error is ``sigma_p = (J^T W J)^-1/2``, scaled by the Birge
   ratio ``sqrt(chi^2 / (n - 1))`` when that exceeds 1 (the frequencies scatter more than
   their errors say).  With one observation the ratio is 1.
4. **The covering range**: ``coverage`` (default 3) standard errors on either side,
   ``[p - 3 sigma, p + 3 sigma]``; the smallest relative half-width ``REL`` about the
   scenario's nominal value that holds it, rounded up to 0.001, is the
   ``--robust-range NAME=REL`` printed; and the half-width about the estimate
   (``--set NAME=p --robust-range NAME=REL``), for a plan on the identified plant.
5. **Damping**: the damping ratio of each mode, the weighted mean over the windows with its
   standard error (the same Birge scaling), reported with the damped ZVD shaper it gives
   (``shaping.shapers.zvd``: ``K = exp(-zeta pi / sqrt(1 - zeta^2))``).  When the
   scenario's model has the damping option (``model_options: {damping: true}``: the
   crane's and the hoist's c1, c2, the joint's c, the beam's Rayleigh c_M, c_K;
   ``plant.damping_parameters``), the values of its damping parameters
   whose linearised modes have the fitted ratios (``models.modes.damping_for_ratios``,
   at the estimate) are reported as the ``--set`` that gives the planner and the
   shapers the plant's damping, with standard errors from the ratios' (``sigma_c^2 =
   diag(J^+ diag(sigma_zeta^2) J^+T)``, ``J = d zeta / d c``, each ratio's with the floor
   ``FREQUENCY_FLOOR``: the decay rate as accurate as the frequency).  The parameter is
   then estimated again with them (the damping moves the modes' natural frequencies a
   little: a ``DAMPING_PASSES`` alternation), unless they are ``--set``.  Without the
   option the ratios are reported, not used.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from ..errors import InputError, require
from ..models.modes import damping_for_ratios, linearised_modes
from ..models.scenarios import load_scenario
from ..shaping.shapers import zvd
from .analysis import EDGE_NS, _moves_of_motion, _moves_of_summaries, open_recording
from .reader import BagError, open_bag
from .report import scale
from .sinusoids import fit_damped_sinusoids

SKIP = 0.02        # s after a move's end left out of its window: 10 drive time constants
MIN_PEAK = 5e-5    # in the sway's unit (m or rad): 0.05 mm, the least motion fitted
FREQUENCY_FLOOR = 2e-5  # relative: the linearised model's accuracy at the recorded amplitude
COVERAGE = 3.0     # standard errors each side that the printed range covers
MIN_SAMPLES = 40   # samples of a window, at least
DAMPING_PASSES = 3  # alternations of the parameter and the damping values (a damped model)


# ----------------------------------------------------------------- the windows
def residual_windows(path, topics=None, sway=None, window=None, skip: float = SKIP) -> dict:
    """The samples of each move's residual window: ``{"sway_measure", "sway_unit",
    "moves", "windows": [{index, plan_id, source, start_s, end_s, t, y}, ...]}``, times in
    s from the first sway sample; BagError for a bag that cannot be read."""
    require("rosbags", "identify")
    path = Path(path)
    reader = open_bag(path)
    try:
        rec = open_recording(path, reader, topics, sway)
        plans, summaries, first_ns = rec.plans, rec.summaries, rec.first_ns
        name, unit, samples = rec.sway, rec.unit, rec.samples()
        if summaries:
            moves = _moves_of_summaries(summaries, {p.plan_id: p for p in plans}, window)
            cuts = [None] * len(moves)
        else:
            moves, det = _moves_of_motion(samples, plans, window, 1e-5, 0.5)
            cuts = [moves[k + 1]["rest"] if k + 1 < len(moves) else None
                    for k in range(len(moves))]
            for k, mv in enumerate(moves):
                later = [j - EDGE_NS - 1 for j in det.jumps if j > mv["end"]]
                cuts[k] = min([c for c in [cuts[k]] + later if c is not None], default=None)
        spans = []
        for mv, cut in zip(moves, cuts):
            lo = mv["end"] + int(round(skip * 1e9))
            hi = mv["end"] + int(round(mv["w"] * 1e9))
            spans.append((lo, hi if cut is None else min(hi, cut)))
        data = [([], []) for _ in moves]
        for t, s, _, _ in samples():
            for k, (lo, hi) in enumerate(spans):
                if lo <= t <= hi:
                    data[k][0].append((t - first_ns) * 1e-9)
                    data[k][1].append(s)
    finally:
        try:
            reader.close()
        except Exception:  # noqa: BLE001
            pass
    windows = []
    for k, (mv, (lo, hi), (t, y)) in enumerate(zip(moves, spans, data)):
        plan_id = mv["summary"].plan_id if mv["summary"] else (mv["plan"].plan_id
                                                                if mv["plan"] else "")
        windows.append({"index": k + 1, "plan_id": plan_id, "source": mv["source"],
                        "start_s": (lo - first_ns) * 1e-9, "end_s": (hi - first_ns) * 1e-9,
                        "t": np.array(t), "y": np.array(y)})
    return {"sway_measure": name, "sway_unit": unit, "moves": len(moves), "windows": windows}


# ----------------------------------------------------------------- the modes
def fit_windows(windows, n_modes: int, guesses, min_peak: float = MIN_PEAK) -> list:
    """Each window's fit: ``{..., "peak", "used", "reason", "modes": [Mode.as_dict()],
    "fit": Fit | None}``."""
    out = []
    for w in windows:
        y = w["y"]
        peak = float(np.max(np.abs(y))) if len(y) else 0.0
        d = {k: w[k] for k in ("index", "plan_id", "source", "start_s", "end_s")}
        d.update(samples=int(len(y)), peak=peak, used=False, reason="", modes=[], fit=None)
        if len(y) < MIN_SAMPLES:
            d["reason"] = f"{len(y)} samples (at least {MIN_SAMPLES} are needed)"
        elif peak < min_peak:
            d["reason"] = f"too little motion (peak {peak:.3g} < {min_peak:.3g})"
        else:
            fit = fit_damped_sinusoids(w["t"], y, n_modes, guesses=guesses)
            if fit is None:
                d["reason"] = f"no fit of {n_modes} damped sinusoids"
            else:
                d.update(used=True, fit=fit, modes=[m.as_dict() for m in fit.modes],
                         relative_rms=fit.relative_rms)
        out.append(d)
    return out


# ----------------------------------------------------------------- the parameter
class _ModeMap:
    """``omega(value)``: the linearised natural frequencies of the plant with
    ``parameter = value`` (the lowest ``n``)."""

    def __init__(self, plant, base: dict, parameter: str, n: int, position=None):
        self.plant, self.base, self.parameter, self.n = plant, dict(base), parameter, n
        self.position = position
        self.index = list(plant.parameter_names).index(parameter)
        self.pv = plant.parameter_vector(base)

    def omega(self, value: float) -> np.ndarray:
        pv = self.pv.copy()
        pv[self.index] = value
        return np.array([w for w, _ in linearised_modes(self.plant, pv,
                                                         self.position)[:self.n]])

    def slope(self, value: float) -> np.ndarray:
        h = 1e-6 * abs(value)
        return (self.omega(value + h) - self.omega(value - h)) / (2 * h)


def birge(chi2: float, n: int) -> float:
    """The Birge ratio ``sqrt(chi^2 / (n - 1))``, at least 1 (1 for one observation)."""
    return max(1.0, math.sqrt(chi2 / (n - 1))) if n > 1 else 1.0


def estimate_parameter(mode_map: _ModeMap, observed, param) -> dict:
    """The weighted least-squares value of the parameter from ``observed`` = [(k, omega,
    sigma), ...] (mode index, fitted frequency and its standard error)."""
    k = np.array([o[0] for o in observed])
    om = np.array([o[1] for o in observed])
    sig = np.hypot([o[2] for o in observed], FREQUENCY_FLOOR * om)

    def resid(x):
        return (mode_map.omega(x[0])[k] - om) / sig

    x0 = min(max(param.nominal, param.minimum * 1.0001), param.maximum * 0.9999)
    res = least_squares(resid, [x0], bounds=([param.minimum], [param.maximum]),
                        x_scale=[abs(x0)], xtol=1e-15, ftol=1e-15, gtol=1e-15,
                        diff_step=[1e-7])
    p = float(res.x[0])
    J = mode_map.slope(p)[k] / sig
    info = float(J @ J)
    if not info > 0:
        raise InputError("--parameter", f"{param.name} does not change the model's mode "
                                        f"frequencies: it cannot be identified from them")
    chi2 = float(res.fun @ res.fun)
    ratio = birge(chi2, len(om))
    return {"estimate": p, "sigma": ratio / math.sqrt(info), "sigma_unscaled":
            1 / math.sqrt(info), "chi2": chi2, "observations": len(om), "birge_ratio": ratio,
            "frequency_floor": FREQUENCY_FLOOR,
            "at_bound": bool(p <= param.minimum * (1 + 1e-9) or p >= param.maximum
                             * (1 - 1e-9)),
            "model_omega_rad_s": [float(w) for w in mode_map.omega(p)]}


def covering_range(nominal: float, estimate: float, sigma: float,
                   coverage: float = COVERAGE) -> dict:
    """The relative half-widths, rounded up to 0.001, of the ranges about the nominal value
    and about the estimate that hold ``estimate +- coverage sigma``."""
    lo, hi = estimate - coverage * sigma, estimate + coverage * sigma
    about_nominal = max(abs(hi - nominal), abs(nominal - lo)) / abs(nominal)
    about_estimate = coverage * sigma / abs(estimate)

    def up(x):
        return math.ceil(x * 1000 - 1e-9) / 1000 if x > 0 else 0.0
    return {"coverage_sigmas": coverage, "low": lo, "high": hi,
            "relative_about_nominal": up(about_nominal),
            "relative_about_estimate": max(up(about_estimate), 0.001)}


def _damping(used, n_modes) -> list:
    """Per mode: the frequency and damping ratio over the windows (weighted means), their
    standard errors (Birge-scaled) and the damped ZVD shaper they give."""
    out = []
    for k in range(n_modes):
        row = {"mode": k + 1}
        for key, sk in (("omega_rad_s", "omega_sigma_rad_s"), ("zeta", "zeta_sigma")):
            v = np.array([w["modes"][k][key] for w in used])
            s = np.array([max(w["modes"][k][sk], 1e-15) for w in used])
            wt = 1 / s**2
            mean = float(np.sum(wt * v) / np.sum(wt))
            chi2 = float(np.sum(((v - mean) / s) ** 2))
            row[key] = mean
            row[sk] = birge(chi2, len(v)) / math.sqrt(float(np.sum(wt)))
        zeta = min(max(row["zeta"], 0.0), 0.999)
        A, T = zvd(row["omega_rad_s"], zeta)
        row["zvd"] = {"amplitudes": [float(a) for a in A], "times_s": [float(t) for t in T]}
        out.append(row)
    return out


def damping_values(plant, pvals, damping: list, position=None) -> dict:
    """The values of ``plant.damping_parameters`` whose linearised modes have the ratios
    of ``damping`` (``_damping``'s rows; negative ratios taken as 0), the other
    parameters at ``pvals``: ``{"values", "sigma", "model_zeta", "mismatch", "set"}``, the
    sigmas propagated from the ratios' through the pseudo-inverse of ``d zeta / d c``,
    each ratio's with a floor ``FREQUENCY_FLOOR`` added in quadrature: the decay rate
    ``zeta omega`` taken as accurate as the frequency, ``FREQUENCY_FLOOR omega`` (the
    fitted ratios are the nonlinear plant's at the recorded amplitude; on noise-free bags
    of the damped crane they differ from the linearised model's by up to 1e-5)."""
    zetas = [max(d["zeta"], 0.0) for d in damping]
    sol = damping_for_ratios(plant, pvals, zetas, position)
    names = list(sol["values"])
    c = np.array([sol["values"][n] for n in names])
    idx = [list(plant.parameter_names).index(n) for n in names]

    def ratios(cv):
        pv = np.asarray(pvals, float).copy()
        pv[idx] = cv
        return np.array([z for _, z in linearised_modes(plant, pv, position)[:len(zetas)]])

    J = np.empty((len(zetas), len(names)))
    for j in range(len(names)):
        h = max(1e-4 * c[j], 1e-4 * float(np.max(c)), 1e-12)
        e = np.zeros(len(names))
        e[j] = h
        J[:, j] = (ratios(c + e) - ratios(c)) / h
    Jp = np.linalg.pinv(J)
    cov = Jp @ np.diag([d["zeta_sigma"] ** 2 + FREQUENCY_FLOOR ** 2 for d in damping]) @ Jp.T
    sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return {"values": sol["values"], "sigma": dict(zip(names, map(float, sigma))),
            "model_zeta": sol["zeta"], "mismatch": sol["mismatch"],
            "set": " ".join(f"--set {n}={v:.6g}" for n, v in sol["values"].items())}


def _estimate(plant, base, parameter, n, obs, param, damping, given, position=None):
    """The parameter's estimate and, for a model with damping parameters, their values
    from the ratios (``damping_values``), alternated ``DAMPING_PASSES`` times: the
    damping values not ``given`` (``--set``) enter the next estimate."""
    est = estimate_parameter(_ModeMap(plant, base, parameter, n, position), obs, param)
    if not plant.damping_parameters:
        return est, None
    base = dict(base)
    for k in range(DAMPING_PASSES + 1):
        pv = plant.parameter_vector({**base, parameter: est["estimate"]})
        damped = damping_values(plant, pv, damping, position)
        free = {k: v for k, v in damped["values"].items() if k not in given}
        if not free or k == DAMPING_PASSES:
            return est, damped
        base.update(free)
        est = estimate_parameter(_ModeMap(plant, base, parameter, n, position), obs, param)


def window_position(plant, sc, position):
    """Where the modes are linearised: None (``plant.home``) for a plant whose modes do not
    depend on its position, else ``position`` (default the scenario's goal: the residual
    windows are at rest at a move's end), one number per actuated coordinate, checked
    (InputError naming ``--position``)."""
    if not plant.position_dependent:
        if position is not None:
            raise InputError("--position", f"the {plant.name} model's modes do not depend on "
                                           f"its position: leave it out")
        return None
    value = sc.goal if position is None else position
    arr = np.atleast_1d(np.asarray(value, float))
    if arr.shape != (plant.n_inputs,) or not np.all(np.isfinite(arr)):
        raise InputError("--position", f"one number per joint ({', '.join(plant.joint_names)})"
                                       f", got {value!r}")
    try:
        if not all(w > 0 for w, _ in linearised_modes(plant, plant.parameter_vector(
                sc.parameters), tuple(arr))):
            raise ValueError
    except (ValueError, np.linalg.LinAlgError):
        raise InputError("--position", f"no vibration modes at {list(arr)}") from None
    return tuple(float(v) for v in arr)


def amplitude_shifts(plant, used, sway, pvals):
    """Each fitted mode's ``amplitude_shift``: the relative rise of its frequency at the
    recorded amplitude over the linearised one (``plant.frequency_shift`` of the mode's
    RMS amplitude over the window, ``A0^2 (1 - exp(-2 s T)) / (2 s T)`` for a decay rate
    ``s`` over ``T``; 0 where the model has none to say).  The observed frequency divided
    by ``1 + shift`` is compared with the linearised model's."""
    for f in used:
        T = max(f["end_s"] - f["start_s"], 0.0)
        for m in f["modes"]:
            x = 2 * m["decay_1_s"] * T
            mean = m["amplitude"] ** 2 * (-math.expm1(-x) / x if abs(x) > 1e-12 else 1.0)
            m["amplitude_shift"] = float(plant.frequency_shift(sway, math.sqrt(mean), pvals))


def identify_bag(path, scenario: str, parameter: str, set_values=None, topics=None,
                 sway=None, window=None, min_peak=None, modes=None,
                 coverage: float = COVERAGE, position=None) -> dict:
    """The identification of ``parameter`` of ``scenario`` from the bag at ``path`` (the
    module docstring); InputError (BagError) when it cannot be made.  ``position``: where
    the windows are at rest, for a plant whose modes depend on it (the hoist's cart and
    cable length; default the scenario's goal)."""
    sc = load_scenario(scenario)
    plant = sc.plant()
    position = window_position(plant, sc, position)
    names = list(plant.parameter_names)
    if parameter not in names:
        raise InputError("--parameter", f"unknown parameter {parameter!r} of {sc.name}; "
                                        f"known: {', '.join(names)}")
    base = {**sc.parameters, **dict(set_values or {})}
    if parameter in (set_values or {}):
        raise InputError("--set", f"{parameter} is the parameter identified: do not --set it")
    plant.parameter_vector(base)  # checks the values
    nominal_modes = linearised_modes(plant, plant.parameter_vector(base), position)
    if not nominal_modes:
        raise InputError("--scenario", f"the {sc.name} model has no vibration mode to fit")
    n = len(nominal_modes) if modes is None else int(modes)
    if not 1 <= n <= len(nominal_modes):
        raise InputError("--modes", f"must be from 1 to {len(nominal_modes)} (the model's "
                                    f"modes), got {modes}")
    for flag, value in (("--min-peak", min_peak), ("--window", window),
                        ("--coverage", coverage)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise InputError(flag, f"must be a number > 0, got {value!r}")
    min_peak = MIN_PEAK if min_peak is None else float(min_peak)
    data = residual_windows(path, topics, sway, window)
    factor, suffix = scale(data["sway_unit"])
    if not data["windows"]:
        raise BagError(path, "no residual windows: the bag holds no move (no MoveSummary of "
                             "an executed move, no motion of the cart)")
    guesses = [w * math.sqrt(1 - z * z) for w, z in nominal_modes[:n]]
    fits = fit_windows(data["windows"], n, guesses, min_peak)
    used = [f for f in fits if f["used"]]
    if not used:
        peak = max(f["peak"] for f in fits)
        if peak < min_peak:
            raise BagError(path, f"the residual windows hold too little motion to fit: "
                                 f"{peak * factor:.3g} {suffix} peak (at least "
                                 f"{min_peak * factor:.3g} {suffix}); record a move of a "
                                 f"nominal (unshaped) plan")
        raise BagError(path, "no residual window could be fitted: " +
                       "; ".join(f"window {f['index']}: {f['reason']}" for f in fits))
    param = plant.parameter(parameter)
    amplitude_shifts(plant, used, data["sway_measure"], plant.parameter_vector(base))
    obs = [(k, m["omega_rad_s"] / (1 + m["amplitude_shift"]), m["omega_sigma_rad_s"])
           for f in used for k, m in enumerate(f["modes"])]
    damping = _damping(used, n)
    est, damped = _estimate(plant, base, parameter, n, obs, param, damping,
                            set(set_values or {}), position)
    nominal_value = float(sc.parameters.get(parameter, param.nominal))
    rng = covering_range(nominal_value, est["estimate"], est["sigma"], coverage)
    for f in fits:
        f.pop("fit")
    return {"bag": str(path), "scenario": sc.name, "parameter": parameter,
            "unit": param.unit, "nominal": nominal_value,
            "fixed_parameters": {k: float(v) for k, v in base.items() if k != parameter},
            "sway_measure": data["sway_measure"], "sway_unit": data["sway_unit"],
            "moves": data["moves"], "windows_used": len(used), "windows": fits,
            "modes_fitted": n, "min_peak": min_peak, "skip_s": SKIP,
            "position": None if position is None else
            [float(v) for v in np.ravel(position)],
            "model_omega_nominal_rad_s": [w for w, _ in nominal_modes[:n]],
            **est, "relative_sigma": est["sigma"] / est["estimate"],
            "ratio_to_nominal": est["estimate"] / nominal_value,
            "range": rng, "damping": damping, "damping_parameters": damped,
            "robust_range": f"{parameter}={rng['relative_about_nominal']:g}",
            "robust_range_about_estimate":
                f"--set {parameter}={est['estimate']:.6g} --robust-range "
                f"{parameter}={rng['relative_about_estimate']:g}"}
