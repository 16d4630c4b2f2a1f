"""PNG figures of a comparison (the papers' Figs. 2-6, 8-12 and the 2016 paper's 12/17) and
of a sweep.  Matplotlib with the non-interactive Agg backend; every axis has its unit."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def pyplot():
    from ..errors import require
    matplotlib = require("matplotlib", "the figures")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _scale(unit):
    return (1e3, "mm") if unit == "m" else (1.0, unit)


def comparison_figures(cmp, out_dir) -> list[str]:
    """Write every figure of ``cmp`` (a run ``Comparison``) to ``out_dir``; their paths."""
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups = [("input shaping", [e for e in cmp.results if e.kind == "shaper"]),
              ("TPBVP", [e for e in cmp.results if e.kind == "tpbvp"])]
    groups = [g for g in groups if g[1]]
    paths = [_profiles_figure(cmp, groups, out, plt)]
    paths += [_sway_figure(cmp, groups, name, out, plt) for name in cmp.measures()]
    for name in cmp.measures():
        paths.append(_sensitivity_figure(cmp, name, out, plt))
        paths.append(_perturbations_figure(cmp, name, out, plt))
    if cmp.case == "joint":
        paths.append(_energy_figure(cmp, out, plt))
    return paths


def _profiles_figure(cmp, groups, out, plt) -> str:
    """Planned speed and reference of each group (Figs. 2-3, 8-9)."""
    pos_unit = cmp.plant.position_unit
    vunit, vname = cmp.plant.input_unit, cmp.plant.input_name
    fig, axes = plt.subplots(len(groups), 2, figsize=(11, 3.6 * len(groups)), squeeze=False)
    for row, (title, evs) in enumerate(groups):
        for ev in evs:
            t = np.linspace(0.0, ev.ref.duration, 3001)
            axes[row, 0].plot(t, ev.ref.velocity(t), label=ev.label)
            axes[row, 1].plot(t, ev.ref.accel(t), label=ev.label)
        axes[row, 0].set_ylabel(f"planned speed [{pos_unit}/s]")
        axes[row, 1].set_ylabel(f"{vname} [{vunit}]")
        for ax in axes[row]:
            ax.set_xlabel("time [s]")
            ax.set_title(title)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle(f"{cmp.case}: planned profiles")
    fig.tight_layout()
    return _save(fig, out / f"{cmp.case}_profiles.png", plt)


def _sway_figure(cmp, groups, name, out, plt) -> str:
    """Sway ``name`` against time on the nominal and the perturbed plant (Figs. 4, 10)."""
    plant = cmp.eval_plant
    pert = ", ".join(f"{k} x {v:g}" for k, v in cmp.sc.perturbation.items())
    scale, unit = _scale(plant.sways[name].unit)
    fig, axes = plt.subplots(len(groups), 2, figsize=(11, 3.6 * len(groups)),
                             squeeze=False, sharey=True)
    for row, (title, evs) in enumerate(groups):
        for ev in evs:
            for col in (0, 1):
                axes[row, col].plot(ev.t, ev.outputs[name][col] * scale, label=ev.label,
                                    lw=1)
        for col, what in enumerate(("nominal plant", f"perturbed plant ({pert})")):
            ax = axes[row, col]
            ax.axvline(evs[0].ref.duration, color="k", lw=0.6, ls=":")
            ax.set_title(f"{title}, {what}")
            ax.set_xlabel("time [s]")
            ax.set_ylabel(f"sway '{name}' [{unit}]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle(f"{cmp.case}: {plant.sways[name].label}", fontsize=10)
    fig.tight_layout()
    return _save(fig, out / f"{cmp.case}_sway_{name}.png", plt)


def _sensitivity_figure(cmp, name, out, plt) -> str:
    """Peak residual and transient sway ``name`` against the sensitivity parameter
    (Figs. 5, 11)."""
    param = cmp.plant.parameter(cmp.sens_param)
    scale, unit = _scale(cmp.eval_plant.sways[name].unit)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ev in cmp.results:
        x, tr, res, _ = cmp.sensitivity(ev, name)
        axes[0].semilogy(x, np.maximum(res * scale, 1e-12), marker=".", label=ev.label)
        axes[1].plot(x, tr * scale, marker=".", label=ev.label)
    for ax, what in zip(axes, ("peak residual", "peak transient")):
        ax.axvline(cmp.p0[cmp.plant.parameter_names.index(param.name)], color="k",
                   lw=0.6, ls=":")
        ax.set_xlabel(f"{param.name} ({param.description}) [{param.unit}]")
        ax.set_ylabel(f"{what} sway '{name}' [{unit}]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.suptitle(f"{cmp.case}: sensitivity to {param.name}")
    fig.tight_layout()
    return _save(fig, out / f"{cmp.case}_sensitivity_{name}.png", plt)


def _perturbations_figure(cmp, name, out, plt) -> str:
    """Peak transient and residual sway ``name`` with one parameter perturbed at a time,
    -/+ (Figs. 6, 12)."""
    scale, unit = _scale(cmp.eval_plant.sways[name].unit)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    n = len(cmp.results)
    width = 0.8 / n
    for k, ev in enumerate(cmp.results):
        labels, tr, res = cmp.bars(ev, name)
        xs = np.arange(len(labels)) + (k - (n - 1) / 2) * width
        axes[0].bar(xs, tr * scale, width, label=ev.label)
        axes[1].bar(xs, res * scale, width, label=ev.label)
    for ax, what in zip(axes, ("peak transient", "peak residual")):
        ax.set_xticks(np.arange(len(cmp.bar_labels)))
        ax.set_xticklabels(cmp.bar_labels, rotation=45, ha="right", fontsize=8)
        ax.set_ylabel(f"{what} sway '{name}' [{unit}]")
        ax.grid(alpha=0.3, axis="y")
    axes[1].legend(fontsize=7)
    fig.suptitle(f"{cmp.case}: one parameter perturbed at a time")
    fig.tight_layout()
    return _save(fig, out / f"{cmp.case}_perturbations_{name}.png", plt)


def _energy_figure(cmp, out, plt) -> str:
    """The joint's residual energy against k (2016 paper, Figs. 12 and 17)."""
    param = cmp.plant.parameter(cmp.sens_param)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for ev in cmp.results:
        x, _, _, energy = cmp.sensitivity(ev, "deflection")
        ax.semilogy(x, np.maximum(energy, 1e-16), marker=".", label=ev.label)
    ax.set_xlabel(f"k ({param.description}) [{param.unit}]")
    ax.set_ylabel("residual energy T + U at tf [J]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title("joint: residual energy against the stiffness")
    fig.tight_layout()
    return _save(fig, out / "joint_residual_energy.png", plt)


def sweep_figure(result, path) -> str:
    """Sensitivity curves (a grid over one parameter) or histograms (Monte Carlo)."""
    plt = pyplot()
    scale, unit = _scale(result.unit)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    keys = ("transient_peak", "residual_peak")
    if result.mode == "grid":
        x = result.samples[:, 0]
        for ax, key in zip(axes, keys):
            ax.plot(x, result.values[key] * scale, marker=".")
            ax.set_xlabel(f"{result.names[0]} [{result.units[0]}]")
            ax.set_ylabel(f"{key.replace('_', ' ')} '{result.sway}' [{unit}]")
            ax.grid(alpha=0.3)
    else:
        for ax, key in zip(axes, keys):
            ax.hist(result.values[key] * scale, bins=30)
            ax.set_xlabel(f"{key.replace('_', ' ')} '{result.sway}' [{unit}]")
            ax.set_ylabel("samples")
            ax.grid(alpha=0.3)
    fig.suptitle(f"{result.scenario}, {result.profile}: {result.mode} over "
                 f"{', '.join(result.names)} ({len(result.samples)} samples)", fontsize=10)
    fig.tight_layout()
    return _save(fig, Path(path), plt)


def _save(fig, path, plt):
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


HOIST_COLORS = {"a": "tab:blue", "b": "tab:orange", "c": "tab:red", "robust": "tab:green",
                "robust-shortest": "tab:olive"}


def hoist_figure(cmp, out_dir, perturbed="L2 x1.2") -> str:
    """``compare hoist``: the load's sway against time for every strategy on the nominal
    plant and with ``perturbed``, each move's end marked, and the residual peaks of every
    parameter set as bars (log scale)."""
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    labels = [lab for lab, _ in cmp.sets]
    k = labels.index(perturbed)
    fig, axes = plt.subplots(3, 1, figsize=(11, 12),
                             gridspec_kw={"height_ratios": [1, 1, 1.1]})
    for ax, index, title in ((axes[0], 0, "nominal plant"), (axes[1], k, perturbed)):
        for st in cmp.strategies:
            color = HOIST_COLORS.get(st.key)
            ax.plot(st.t, st.sway[index] * 1e3, color=color, lw=1.2,
                    label=f"{st.label} ({st.move.duration:.2f} s)")
            ax.axvline(st.move.duration, color=color, ls=":", lw=1)
        ax.set_xlabel("time [s] (dotted: each move's end)")
        ax.set_ylabel("load offset from the cart [mm]")
        ax.set_title(f"sway, {title}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    ax = axes[2]
    n = len(cmp.strategies)
    width = 0.8 / n
    x = np.arange(len(labels))
    for i, st in enumerate(cmp.strategies):
        res = np.array([f.residual_peak for f in st.figures]) * 1e3
        xs = x + (i - (n - 1) / 2) * width
        ax.bar(xs, np.maximum(res, 1e-6), width, color=HOIST_COLORS.get(st.key),
               label=st.label)
        for xi, r in zip(xs, res):
            if r < 1e-3:
                ax.text(xi, 1.2e-3, "< 0.001", rotation=90, ha="center", va="bottom",
                        fontsize=7)
    ax.set_yscale("log")
    ax.set_ylim(1e-3, 1e2)
    ax.set_xticks(x)
    ax.set_xticklabels(labels, fontsize=9)
    ax.set_ylabel(f"residual peak [mm], {cmp.rows()[0]['residual_window_s']:g} s after the end")
    ax.set_title("residual peak per plant, one parameter changed (colours as above)")
    ax.grid(alpha=0.3, axis="y", which="major")
    U, Uh = cmp.setup.u_max
    fig.suptitle(f"hoist: travel 0.3 m while hoisting 0.8 -> 0.47 m, |v_cart| <= {U:g}, "
                 f"|v_hoist| <= {Uh:g} m/s^2")
    fig.tight_layout()
    return _save(fig, out / "hoist_comparison.png", plt)
