"""The trade-off shaper users judge by (issue 22, section 3): how wide a frequency error a
move tolerates, and what it costs in time (``compare crane --tradeoff --u-max U``).

**Bands.**  A band of +-b is the first mode's frequency within omega0 (1 -+ b) (omega0 the
nominal first linearised mode, ``models.modes``).  It is realised through the upper cable
length L1 (omega1 falls as L1 grows; L1 = omega1^-1(omega)) where L1 can reach it, and
else through g (every mode of the pendulums scales with sqrt(g): g = g0 (omega/omega0)^2):
the crane's omega1 tends to 1.367 omega0 as L1 -> 0, so +50 % is out of L1's reach and
that band is realised through g, with ``L1_range`` [null, L1 at -50 %].  ``points``
plants, evenly spaced in frequency across the band, are where every move is checked.

**Residual limit.**  5 % (``RESIDUAL_FRACTION``) of the residual of the unshaped shortest
move (the bang-bang at U, rigid, no shaper) at the nominal plant: one number, the same
for every row and strategy (the residual peak of the sway ``physical`` in the scenario's
3 s window after the move, re-simulated).

**Shapers.**  ZV, ZVD, EI, EI2, EI3 (Vtol 5 %) designed at the nominal modes, impulse
times rounded to 1 ms, shaping a bang-bang base (the rigid time-optimal move; positive
impulses summing to 1 keep its peak, so the shaped move is within U when the base is).
Two designs are tried, one shaper on the first mode only and one cascaded on both modes
(``shapers.design``), and the shorter kept.  The base duration Tb >= 2 sqrt(D / U) is
searched on the 1 ms grid for the shortest total tf = Tb + delay whose worst residual
over the band is within the limit: scanned upward in the closed-form linearised residual
(``shaping.linear_residual``), and each candidate re-simulated on every plant of the band
(``range_study.residuals_over``: solve_ivp, DOP853, rtol 1e-10, the nonlinear model).  A
candidate that fails lowers the scan's threshold by the ratio of the two residuals there;
the answer is one that passes re-simulated with the move 1 ms shorter failing
re-simulated.  A longer, slower base always meets a band eventually (its excitation
falls as 1 / Tb^2), so the scan stops at ``T_CAP`` s: null beyond.  The unshaped
bang-bang searched the same way is reported as ``unshaped_s``.

**Range plan.**  ``verified.range_shortest.shortest_over_range`` over the band's
parameter interval [lo, hi] (its centre with the half-width (hi - lo) / (hi + lo)), with
the limit as its tolerance, re-simulated here on the band's plants like the shapers: a
plan over the limit there keeps its duration with ``meets_limit`` false (the table marks
it "over"; it is not counted as the shortest).
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from ..models.modes import linearised_modes
from ..models.scenarios import load_scenario
from ..shaping.linear_residual import LinearResidual
from ..shaping.profiles import ShapedProfile
from ..shaping.shapers import design
from ..verified.range_bound import linear_systems
from .range_study import residuals_over

BANDS = (0.10, 0.20, 0.35, 0.50)
SHAPERS = {"zv": "ZV", "zvd": "ZVD", "ei": "EI", "ei2": "EI2", "ei3": "EI3"}
STRATEGIES = (*SHAPERS, "range")
RESIDUAL_FRACTION = 0.05
VTOL = 0.05
T_CAP = 10.0        # s: the longest shaped move searched
GRID = 1e-3         # s: the durations' and the impulses' grid
PREDICT_DT = 4e-3   # s: the sampling of the predicted residual window
MAX_CHECKS = 12     # re-simulations per search


def first_mode(plant, pvals) -> float:
    return linearised_modes(plant, pvals)[0][0]


def _length_for(plant, p0, omega, lo=1e-4, hi=50.0):
    """L1 whose first mode is ``omega`` (the others nominal), None out of reach."""
    i = plant.parameter_names.index("L1")

    def f(L1):
        p = p0.copy()
        p[i] = L1
        return first_mode(plant, p) - omega

    if f(lo) < 0 or f(hi) > 0:
        return None
    return brentq(f, lo, hi, xtol=1e-12)


def band_plants(plant, sc, band: float, points: int, via: str = "L1") -> dict:
    """The band's frequencies, how they are realised (``via`` L1 where it reaches, else
    g), the parameter name and factors of the nominal value per plant, and the ranges."""
    p0 = plant.parameter_vector(sc.parameters)
    w0 = first_mode(plant, p0)
    omegas = w0 * (1 + band * np.linspace(-1.0, 1.0, points))
    L10 = sc.parameters["L1"]
    lengths = [_length_for(plant, p0, w) for w in (omegas[-1], omegas[0])]
    l1_range = [None if v is None else float(v) for v in lengths]
    g0 = sc.parameters["g"]
    g_range = [g0 * (1 - band) ** 2, g0 * (1 + band) ** 2]
    if via == "L1" and lengths[0] is not None:
        values = np.array([_length_for(plant, p0, w) for w in omegas])
        name, nominal, interval = "L1", L10, l1_range
    else:
        values = g0 * (omegas / w0) ** 2
        name, nominal, interval = "g", g0, g_range
    lo, hi = interval
    return {"band": band, "omega0": w0, "omegas": omegas, "via": name,
            "factors": values / nominal, "L1_range": l1_range, "g_range": g_range,
            "centre": (lo + hi) / 2, "half_width": (hi - lo) / (hi + lo)}


class BandCheck:
    """Re-simulated residuals of moves over one band's plants (cached by duration)."""

    def __init__(self, plant, sc, info):
        self.plant, self.sc, self.info = plant, sc, info
        self.names = (info["via"],)
        self.grid = np.asarray(info["factors"])[:, None]
        self.simulations = 0

    def residuals(self, ref, duration, breakpoints) -> np.ndarray:
        self.simulations += 1
        res, _ = residuals_over(self.plant, self.sc, self.names, self.grid, ref, duration,
                                breakpoints)
        return res


def shaped_bangbang(distance, base, A, T) -> ShapedProfile:
    """The bang-bang of ``base`` s shaped by (A, T) (times on the 1 ms grid)."""
    tf = round((base + T[-1]) / GRID) * GRID
    return ShapedProfile("bangbang", distance, tf, A, T, sample_period=GRID)


def shortest_over_band(predictor, check, distance, A, T, base_min, limit) -> dict:
    """The shortest shaped bang-bang (module docstring) within ``limit`` over the band:
    {duration_s, base_s, worst, shorter_worst, residuals, predicted, simulations} or
    {duration_s: None, ...} when none is within ``T_CAP``."""
    bases = np.arange(round(base_min / GRID), round((T_CAP - T[-1]) / GRID) + 1) * GRID
    if not len(bases):
        return {"duration_s": None, "reason": f"the shaper's delay exceeds {T_CAP:g} s"}
    pred = np.full(len(bases), np.nan)
    done = 0
    cache = {}

    def predicted_upto(k):
        nonlocal done
        if k >= done:
            hi = min(len(bases), max(k + 1, done + 500))
            pred[done:hi] = predictor.peaks(A, T, bases[done:hi]).max(axis=1)
            done = hi

    def first_below(thr, start=0):
        k = start
        while k < len(bases):
            predicted_upto(k)
            hits = np.nonzero(pred[k:done] <= thr)[0]
            if len(hits):
                return k + int(hits[0])
            k = done
        return None

    def simulate(k):
        if k not in cache:
            ref = shaped_bangbang(distance, bases[k], A, T)
            cache[k] = check.residuals(ref, ref.duration, ref.breakpoints)
        return cache[k]

    def found(k):
        res = simulate(k)
        shorter = simulate(k - 1).max() if k > 0 else None
        return {"duration_s": float(round(bases[k] + T[-1], 3)),
                "base_s": float(round(bases[k], 3)),
                "delay_s": round(float(T[-1]), 3), "worst": float(res.max()),
                "worst_at": int(np.argmax(res)),
                "shorter_worst": None if shorter is None else float(shorter),
                "meets_limit": True, "residuals": res.tolist(), "predicted": float(pred[k]),
                "simulations": len(cache)}

    thr, k = limit, first_below(limit)
    while k is not None and len(cache) < MAX_CHECKS:
        res = simulate(k)
        if res.max() <= limit:
            while k > 0 and simulate(k - 1).max() <= limit:
                if len(cache) >= MAX_CHECKS:
                    break
                k -= 1  # the prediction was pessimistic here: step down
            else:
                return found(k)
            break
        thr = min(thr, pred[k] * limit / res.max() * (1 - 1e-3))
        k = first_below(thr, k + 1)
    if k is None:
        return {"duration_s": None, "simulations": len(cache),
                "reason": f"no move of at most {T_CAP:g} s meets the band (linearised scan)"}
    return {"duration_s": None, "simulations": len(cache),
            "reason": f"not settled in {MAX_CHECKS} re-simulations"}


def _shaper_column(key, plant, sc, modes, predictor, check, base_min, limit):
    """The shorter of the first-mode-only and the both-modes design of shaper ``key``."""
    D = sc.goal - sc.start
    best = None
    for label, ms in (("first mode", modes[:1]), ("both modes", modes[:2])):
        A, T = design(SHAPERS[key], ms, GRID, **({"vtol": VTOL} if "ei" in key else {}))
        got = shortest_over_band(predictor, check, D, A, T, base_min, limit)
        got["design"] = label
        if best is None or (got["duration_s"] is not None and
                            (best["duration_s"] is None
                             or got["duration_s"] < best["duration_s"])):
            best = got
    return best


def _range_column(plant, sc, info, limit, u_max, check, time_limit):
    """The range plan's shortest move over the band's interval, re-simulated here."""
    from ..planning.reference import PlanReference
    from ..verified.range_shortest import shortest_over_range

    name = info["via"]
    params = {**sc.parameters, name: info["centre"]}
    found = shortest_over_range(plant, params, {name: info["half_width"]}, limit,
                                start=sc.start, goal=sc.goal, window=sc.residual_window,
                                u_max=u_max, time_limit=time_limit)
    out = {"status": str(found.status), "message": found.message,
           "refused_s": found.refused, "refused_by": found.refused_by}
    if not found.success:
        return {"duration_s": None, **out}
    plan = found.range_plan.plan
    res = check.residuals(PlanReference(plan), float(plan.duration), plan.v_poly.x)
    return {"duration_s": round(float(found.duration), 3), "worst": float(res.max()),
            "worst_at": int(np.argmax(res)), "meets_limit": bool(res.max() <= limit),
            "residuals": res.tolist(), **out}


def tradeoff(u_max: float, case: str = "crane", bands=BANDS, strategies=STRATEGIES,
             points: int = 41, via: str = "L1", unshaped: bool = True,
             time_limit: float = 120.0, progress=None) -> dict:
    """The rows of the module docstring, as a dict (``tradeoff.json``)."""
    if case != "crane":
        raise InputError("case", "the trade-off is for the crane (the shapers' first mode "
                                 "and its L1 range)")
    u_max = float(u_max)
    if not math.isfinite(u_max) or u_max <= 0:
        raise InputError("u_max", f"must be a positive bound on |v|, got {u_max}")
    bad = [s for s in strategies if s not in STRATEGIES]
    if bad:
        raise InputError("strategies", f"unknown {', '.join(bad)}; known: "
                                       f"{', '.join(STRATEGIES)}")
    if int(points) != points or points < 3:
        raise InputError("points", f"at least 3 plants per band, got {points}")
    if via not in ("L1", "g"):
        raise InputError("via", f"L1 or g, got {via!r}")
    for b in bands:
        if not 0 < b < 1:
            raise InputError("bands", f"a band is a fraction in (0, 1), got {b}")
    t0 = time.perf_counter()
    sc = load_scenario(case)
    plant = sc.plant()
    p0 = plant.parameter_vector(sc.parameters)
    modes = linearised_modes(plant, p0)
    D = sc.goal - sc.start
    base_min = math.ceil(2 * math.sqrt(abs(D) / u_max) / GRID - 1e-9) * GRID
    plain = ShapedProfile("bangbang", D, base_min, sample_period=GRID)
    nominal = BandCheck(plant, sc, {"via": "L1", "factors": [1.0]})
    unshaped_residual = float(nominal.residuals(plain, base_min, plain.breakpoints)[0])
    limit = RESIDUAL_FRACTION * unshaped_residual
    drop = [plant.position_index, plant.velocity_index]
    rows = []
    for band in bands:
        info = band_plants(plant, sc, band, int(points), via)
        P = np.tile(p0, (len(info["factors"]), 1))
        P[:, plant.parameter_names.index(info["via"])] *= info["factors"]
        predictor = LinearResidual(linear_systems(plant, P, sc.start, plant.cost_sway), drop,
                                   D, sc.residual_window, PREDICT_DT)
        check = BandCheck(plant, sc, info)
        durations, details = {}, {}
        for key in strategies:
            if key == "range":
                got = _range_column(plant, sc, info, limit, u_max, check, time_limit)
            else:
                got = _shaper_column(key, plant, sc, modes, predictor, check, base_min,
                                     limit)
            durations[key], details[key] = got["duration_s"], got
            if progress:
                progress(f"+-{100 * band:g} %, {key}: {got['duration_s']}")
        row = {"band": band, "omega_range": [float(info["omegas"][0]),
                                             float(info["omegas"][-1])],
               "L1_range": info["L1_range"], "realised_by": info["via"],
               "parameter_range": [info["centre"] * (1 - info["half_width"]),
                                   info["centre"] * (1 + info["half_width"])],
               "durations_s": durations, "residual_limit": limit, "checks": details}
        if unshaped:
            got = shortest_over_band(predictor, check, D, np.array([1.0]), np.array([0.0]),
                                     base_min, limit)
            row["unshaped_s"], details["unshaped"] = got["duration_s"], got
        row["omegas"] = info["omegas"].tolist()
        rows.append(row)
    return {"case": case, "u_max": u_max, "unit": plant.input_unit, "distance": D,
            "sway": plant.cost_sway, "sway_unit": plant.sways[plant.cost_sway].unit,
            "omega0": float(modes[0][0]), "modes": [list(m) for m in modes],
            "residual_fraction": RESIDUAL_FRACTION, "vtol": VTOL,
            "unshaped_residual": unshaped_residual, "unshaped_duration_s": base_min,
            "residual_limit": limit, "residual_window_s": sc.residual_window,
            "points": int(points), "via": via, "t_cap_s": T_CAP, "strategies":
            list(strategies), "rows": rows, "elapsed_s": time.perf_counter() - t0}


LABELS = {"zv": "ZV", "zvd": "ZVD", "ei": "EI", "ei2": "EI2 (2-hump)", "ei3": "EI3 (3-hump)",
          "range": "range plan", "unshaped": "unshaped bang-bang"}


def _fmt(v, digits=3):
    return "–" if v is None else f"{v:.{digits}f}"


def tradeoff_markdown(result: dict) -> str:
    """The table of a ``tradeoff``: the shortest move per band and strategy."""
    keys = list(result["strategies"]) + (["unshaped"] if "unshaped_s" in
                                         (result["rows"] or [{}])[0] else [])
    scale, unit = (1e3, "mm") if result["sway_unit"] == "m" else (1.0, result["sway_unit"])
    lines = [f"### Shortest move within |v| <= {result['u_max']:g} {result['unit']} whose "
             f"residual stays <= {result['residual_limit'] * scale:.3g} {unit} over the "
             f"band ({result['case']}, {result['distance']:g} m)", "",
             "| band | omega1 [rad/s] | L1 [m] | realised by | "
             + " | ".join(f"{LABELS[k]} [s]" for k in keys) + " |",
             "|---|---|---|---|" + "---|" * len(keys)]
    for r in result["rows"]:
        vals = {**r["durations_s"], **({"unshaped": r["unshaped_s"]} if "unshaped_s" in r
                                       else {})}
        known = [v for k, v in vals.items() if v is not None and k != "unshaped"
                 and r["checks"].get(k, {}).get("meets_limit", True)]
        best = min(known) if known else None
        cells = []
        for k in keys:
            v = vals.get(k)
            check = r["checks"].get(k, {})
            text = _fmt(v)
            if v is not None and not check.get("meets_limit", True):
                text += f" (over: {check['worst'] * scale:.3g} {unit})"
            cells.append(f"**{text}**" if v is not None and v == best else text)
        lo, hi = r["L1_range"]
        lr = f"{_fmt(lo)} – {_fmt(hi)}" if lo is not None else f"(unreachable) – {_fmt(hi)}"
        w = r["omega_range"]
        lines.append(f"| +-{100 * r['band']:g} % | {w[0]:.3f} – {w[1]:.3f} | {lr} | "
                     f"{r['realised_by']} | " + " | ".join(cells) + " |")
    lines += ["", f"Residual limit: {100 * result['residual_fraction']:g} % of the unshaped "
                  f"shortest move's residual ({result['unshaped_duration_s']:.3f} s "
                  f"bang-bang at U, {result['unshaped_residual'] * scale:.4g} {unit} at the "
                  f"nominal plant).  Each duration re-simulated (solve_ivp) on "
                  f"{result['points']} plants evenly spaced in frequency across the band; "
                  f"the move 1 ms shorter fails there; '–': none within "
                  f"{result['t_cap_s']:g} s (shapers) or the range plan found none."]
    return "\n".join(lines) + "\n"


def _residual_panel(bx, result, r, keys, style, scale, unit):
    """The re-simulated residual across the band of row ``r``, per strategy."""
    err = 100 * (np.asarray(r["omegas"]) / result["omega0"] - 1)
    for k in keys:
        c = r["checks"][k]
        if c.get("residuals") is None:
            continue
        color, marker = style[k]
        ax_label = f"{LABELS[k]}, {c['duration_s']:.3f} s"
        bx.plot(err, np.asarray(c["residuals"]) * scale, marker[1:], color=color,
                label=ax_label, lw=2 if k == "range" else 1.3)
    bx.axhline(r["residual_limit"] * scale, color="r", ls=":", lw=1.2,
               label=f"limit {r['residual_limit'] * scale:.3g} {unit}")
    bx.set_ylim(0, 1.25 * r["residual_limit"] * scale)
    bx.set_xlabel(f"first-mode frequency error [%] (realised by {r['realised_by']})")
    bx.set_ylabel(f"residual sway, re-simulated [{unit}]")
    bx.set_title(f"each strategy's shortest move over +-{100 * r['band']:g} %",
                 fontsize=10)
    bx.grid(alpha=0.3)
    bx.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))


def tradeoff_figure(result: dict, path, band: float | None = None) -> str:
    """Left: the shortest duration against the band per strategy.  Right: the
    re-simulated residual across one band (``band``, default +-20 % or the first) of each
    strategy's move, with the limit."""
    from .plots import pyplot
    plt = pyplot()
    scale, unit = (1e3, "mm") if result["sway_unit"] == "m" else (1.0, result["sway_unit"])
    rows = result["rows"]
    keys = list(result["strategies"]) + (["unshaped"] if rows and "unshaped_s" in rows[0]
                                         else [])
    style = {k: (f"C{i}", "o-") for i, k in enumerate(result["strategies"])}
    style["unshaped"] = ("0.5", "s--")
    if "range" in style:
        style["range"] = ("k", "D-")
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, 5.2),
                                 gridspec_kw={"width_ratios": [1, 1.25]})
    for k in keys:
        x = [100 * r["band"] for r in rows]
        checks = [r["checks"][k] for r in rows]
        y = [c["duration_s"] for c in checks]
        xs = [a for a, b in zip(x, y) if b is not None]
        ys = [b for b in y if b is not None]
        color, marker = style[k]
        ax.plot(xs, ys, marker, color=color, lw=2 if k == "range" else 1.3, label=LABELS[k])
        for a, b in zip(x, y):
            if b is None:
                ax.plot([a], [result["t_cap_s"]], "x", color=color, ms=9)
    via = {r["realised_by"] for r in rows}
    if len(via) > 1:
        for r in rows:
            if r["realised_by"] != result["via"]:
                ax.annotate(f"via {r['realised_by']}", (100 * r["band"], ax.get_ylim()[0]),
                            xytext=(0, 6), textcoords="offset points", ha="center",
                            fontsize=8)
    ax.set_xlabel("frequency band of the first mode, +- [%]")
    ax.set_ylabel("shortest move meeting the band [s]")
    ax.set_title(f"{result['case']}: {result['distance']:g} m within |v| <= "
                 f"{result['u_max']:g} {result['unit']}, residual <= "
                 f"{result['residual_limit'] * scale:.3g} {unit} over the band\n"
                 f"(x: none within {result['t_cap_s']:g} s)", fontsize=10)
    ax.set_xticks([100 * r["band"] for r in rows])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    pick = [r for r in rows if band is not None and abs(r["band"] - band) < 1e-9] or \
        [r for r in rows if abs(r["band"] - 0.2) < 1e-9] or rows[:1]
    if pick:
        _residual_panel(bx, result, pick[0], keys, style, scale, unit)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def write_tradeoff_outputs(result: dict, out_dir, json_safe=lambda x: x) -> list[str]:
    """``tradeoff.json`` and ``tradeoff.png`` in ``out_dir`` (the table is printed)."""
    import json
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "tradeoff.json").write_text(json.dumps(json_safe(result), indent=2) + "\n")
    return [str(out / "tradeoff.json"), tradeoff_figure(result, out / "tradeoff.png")]
