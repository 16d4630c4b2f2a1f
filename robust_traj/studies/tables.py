"""Markdown tables shaped like the papers' Tables 1-4 (and a joint table for the 2016
paper), with the paper's printed value beside each of ours where the paper has one:
``ours (paper)``."""
from __future__ import annotations

import math

from .paper_values import PAPER


def _fmt(x, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if x != 0 and abs(x) < 10 ** -digits:
        return f"{x:.3e}"
    return f"{x:.{digits}f}"


def _cell(ours, paper, digits=3):
    if paper is None:
        return _fmt(ours, digits)
    return f"{_fmt(ours, digits)} ({_fmt(paper, digits)})"


def comparison_tables(cmp) -> str:
    paper = PAPER.get(cmp.paper_key, {})
    plant = cmp.eval_plant
    lines = [f"# {cmp.case}: {cmp.sc.description}", ""]
    lines.append(f"Planning model `{cmp.plant.structure}`, evaluation model "
                 f"`{plant.structure}`; modes (rad/s): "
                 + ", ".join(f"{w:.4g}" for w, _ in cmp.modes)
                 + f"; residual window {cmp.window:g} s after tf; perturbed: "
                 + ", ".join(f"{k} x {v:g}" for k, v in cmp.sc.perturbation.items())
                 + ". Cells: ours (paper)."
                 + (f" This case: {cmp.spec.note}." if cmp.spec.note else ""))
    lines.append("")
    unit = plant.input_unit
    jerk_unit = unit.replace("s^2", "s^3") if unit.endswith("s^2") else f"{unit}/s"
    lines += [f"## Reference ({cmp.plant.input_name}) and actual input", "",
              f"| Test | v max [{unit}] | v RMS [{unit}] | jerk max [{jerk_unit}] | "
              f"jerk RMS [{jerk_unit}] | v RMS over tf+Tc | jerk RMS over tf+Tc | "
              f"actual max [{unit}] | actual RMS [{unit}] | "
              "shaper delay [s] |", "|---|---|---|---|---|---|---|---|---|---|"]
    ta = paper.get("table_a", {})
    for ev in cmp.results:
        p = ta.get(ev.label, (None,) * 4)
        m = ev.metrics
        lines.append(f"| {ev.label} | {_cell(m['v_max'], p[0])} | {_cell(m['v_rms'], p[1])} | "
                     f"{_cell(m['jerk_max'], p[2])} | {_cell(m['jerk_rms'], p[3])} | "
                     f"{_cell(m.get('v_rms_conv'), p[1] if m.get('v_rms_conv') else None)} | "
                     f"{_cell(m.get('jerk_rms_conv'), p[3] if m.get('jerk_rms_conv') else None)} | "
                     f"{_fmt(m.get('a_max'))} | {_fmt(m.get('a_rms'))} | {_fmt(ev.delay)} |")
    ts = paper.get("table_s", {})
    for name in cmp.measures():
        sw = plant.sways[name]
        scale, u = (1e3, "mm") if sw.unit == "m" else (1.0, sw.unit)
        lines += ["", f"## Sway `{name}` [{u}]: {sw.label}", "",
                  "| Test | Transient peak | Transient RMS | Residual peak | "
                  "Residual peak, perturbed | Residual p-p, perturbed |",
                  "|---|---|---|---|---|---|"]
        use_paper = name == "paper" or (cmp.paper_key == "beam")
        for ev in cmp.results:
            a, b = cmp.sway_figures(ev, name, 0), cmp.sway_figures(ev, name, 1)
            p = ts.get(ev.label, (None,) * 4) if use_paper else (None,) * 4
            lines.append(f"| {ev.label} | {_cell(a['transient_peak'] * scale, p[0])} | "
                         f"{_cell(a['transient_rms'] * scale, p[1])} | "
                         f"{_cell(a['residual_peak'] * scale, p[2])} | "
                         f"{_cell(b['residual_peak'] * scale, p[3])} | "
                         f"{_fmt(b['residual_p2p'] * scale, 4)} |")
    if cmp.case == "joint":
        p2p = paper.get("p2p_perturbed", {})
        lines += ["", "## Residual energy E = T + k (d^2/2 + d^4/4) at tf [J]", "",
                  "| Test | duration [s] | E nominal | E perturbed | "
                  "residual p-p perturbed [rad] (paper) |", "|---|---|---|---|---|"]
        for ev in cmp.results:
            b = cmp.sway_figures(ev, "deflection", 1)
            lines.append(f"| {ev.label} | {ev.ref.duration:g} | "
                         f"{cmp.residual_energy(ev, 0):.3e} | {cmp.residual_energy(ev, 1):.3e} | "
                         f"{_cell(b['residual_p2p'], p2p.get(ev.label), 4)} |")
    lines.append("")
    return "\n".join(lines)


def hoist_table(cmp) -> str:
    """``compare hoist``: per strategy the total time, the nominal residual and transient
    peaks, the residual with each perturbed parameter and the worst (mm)."""
    rows = cmp.rows()
    sets = list(rows[0]["residual_peak_perturbed_mm"])
    U, Uh = cmp.setup.u_max
    lines = ["# hoist: travel 0.3 m while hoisting 0.8 m -> 0.47 m, under the same bounds", "",
             f"Bounds |v_cart| <= {U:g} m/s^2, |v_hoist| <= {Uh:g} m/s^2. Sway: the load's "
             f"horizontal offset from the cart [mm]; residual peak in the "
             f"{rows[0]['residual_window_s']:g} s after each move's end, transient peak "
             "during it. Shapers: ZVD of the first mode, poly5 base profiles "
             "(`robust_traj/studies/hoist_study.py`).", "",
             "| strategy | total time [s] | peak v cart / hoist [m/s^2] | residual, nominal | "
             "transient, nominal | worst residual (of) |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['label']} | {r['total_time_s']:.3f} | {r['v_cart_max']:.3f} / "
                     f"{r['v_hoist_max']:.3f} | {_fmt(r['residual_peak_mm'])} | "
                     f"{_fmt(r['transient_peak_mm'], 1)} | {_fmt(r['worst_residual_mm'])} "
                     f"({r['worst_perturbation']}) |")
    lines += ["", "## Residual peak [mm] with one parameter changed", "",
              "| strategy | " + " | ".join(sets) + " |",
              "|---|" + "---|" * len(sets)]
    for r in rows:
        lines.append(f"| {r['label']} | " + " | ".join(
            _fmt(r["residual_peak_perturbed_mm"][k]) for k in sets) + " |")
    lines += ["", "## Designs", ""]
    for r in rows:
        lines.append(f"- {r['label']}: " + _design(r))
    lines.append("")
    return "\n".join(lines)


def _design(row) -> str:
    if row["strategy"] == "a":
        return (f"cable alone {row['hoist_time_s']:.2f} s (poly5), then the travel "
                f"{row['travel_time_s']:.2f} s, ZVD at l = {row['design_length_m']:g} m "
                f"(T = {row['period_s']:.4f} s)")
    if row["strategy"] == "b":
        return (f"ZVD at l = {row['design_length_m']:g} m (T = {row['period_s']:.4f} s), "
                "cable poly5 over the whole move")
    if row["strategy"] == "c":
        T0, T1 = row["period_s"]
        return (f"ZVD times k T(l(t))/2, T from {T0:.4f} s to {T1:.4f} s, cable poly5 "
                "over the whole move")
    extra = (f"; {row['plans_tried']} plans solved, {row['refused_s']:.3f} s refused "
             f"({row['refused_by']})" if "plans_tried" in row else "")
    return f"{row['duration_rule']}, effort {row['effort']:.4g} ({row['message']}){extra}"
