"""The report of a bag's analysis: the text table of ``robust-traj analyze-bag``, and the
plot of sway against time (a min/max envelope of bounded size, the moves shaded)."""
from __future__ import annotations

from pathlib import Path

from ..errors import require

PLOT_BUCKETS = 2000


class Envelope:
    """Min/max of a signal in time buckets whose width doubles when there are more than
    ``PLOT_BUCKETS`` of them: bounded memory for any length."""

    def __init__(self, width_ns: int = 1_000_000):
        self.width = width_ns
        self.t0 = None
        self.buckets = {}  # index -> [min, max, min_x, max_x]

    def add(self, t, s, x):
        if self.t0 is None:
            self.t0 = t
        k = (t - self.t0) // self.width
        b = self.buckets.get(k)
        if b is None:
            self.buckets[k] = [s, s, x, x]
            if len(self.buckets) > PLOT_BUCKETS:
                self._coarsen()
        else:
            b[0], b[1] = min(b[0], s), max(b[1], s)
            b[2], b[3] = min(b[2], x), max(b[3], x)

    def _coarsen(self):
        merged = {}
        for k, b in self.buckets.items():
            m = merged.get(k // 2)
            if m is None:
                merged[k // 2] = list(b)
            else:
                m[0], m[1] = min(m[0], b[0]), max(m[1], b[1])
                m[2], m[3] = min(m[2], b[2]), max(m[3], b[3])
        self.buckets = merged
        self.width *= 2


def scale(unit: str):
    """(factor, suffix) of the reported figures: m -> mm, rad -> mrad."""
    return {"m": (1e3, "mm"), "rad": (1e3, "mrad")}.get(unit, (1.0, unit or "unit"))


def plot_sway(path, env: Envelope, result: dict, t_first: int):
    """Sway (min/max envelope) and actuated coordinate against time, moves shaded."""
    matplotlib = require("matplotlib", "analyze-bag --plot")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted(env.buckets)
    t, s, x = [], [], []
    f = result["factor"]
    for k in keys:
        b = env.buckets[k]
        tk = (env.t0 - t_first + k * env.width + env.width / 2) * 1e-9
        t += [tk, tk]
        s += [b[0] * f, b[1] * f]
        x += [b[2], b[3]]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(t, s, lw=0.8, color="tab:blue", label=f"{result['sway_measure']} sway")
    thr = result["moves"][0]["settle_threshold"] * f if result["moves"] else None
    if thr:
        for sign in (1, -1):
            ax.axhline(sign * thr, color="0.4", lw=0.6, ls="--")
    for m in result["moves"]:
        ax.axvspan(m["start_s"], m["end_s"], color="tab:green", alpha=0.15, lw=0)
        ax.axvspan(m["end_s"], m["end_s"] + m["residual_window_s"], color="tab:orange",
                   alpha=0.12, lw=0)
        res = m.get(f"residual_peak_{result['unit']}")
        label = f"move {m['index']}" + (f"\nresidual {res:.3g}" if res is not None else "")
        ax.text(m["start_s"], 0.98, label, transform=ax.get_xaxis_transform(),
                va="top", fontsize=8)
        ax2.axvspan(m["start_s"], m["end_s"], color="tab:green", alpha=0.15, lw=0)
    ax.set_ylabel(f"sway ({result['unit']})")
    ax.set_title(f"{Path(result['bag']).name}: {result['sway_topic']}, {len(result['moves'])} "
                 f"move(s); green: move, orange: residual window, dashed: settle threshold",
                 fontsize=9)
    ax.grid(alpha=0.3)
    ax2.plot(t, x, lw=0.8, color="k")
    ax2.set_ylabel("actuated")
    ax2.set_xlabel("time since the first sway sample (s)")
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def format_report(result: dict) -> str:
    """The text report of ``robust-traj analyze-bag``."""
    u = result["unit"]
    lines = [f"{result['bag']}: {len(result['moves'])} move(s); {result['sway_measure']} sway "
             f"on {result['sway_topic']} ({result['samples']} samples over "
             f"{result['span_s']:.3f} s), figures in {u}"]
    if result["skipped_messages"]:
        lines.append(f"skipped {result['skipped_messages']} bad message(s): "
                     + "; ".join(f"{e['topic']} at log time {e['log_time_ns']}: {e['error']}"
                                 for e in result["skipped_examples"][:3]))
    if not result["moves"]:
        lines.append("no moves in this bag")
        return "\n".join(lines)
    fmt = lambda v, spec: ("-" if v is None else format(v, spec))  # noqa: E731
    head = (f"{'move':>4} {'plan':<24} {'start_s':>9} {'end_s':>9} {'peak':>9} {'rms':>9} "
            f"{'residual':>9} {'settle_s':>8} {'predicted':>9} {'diff':>9}")
    lines.append(head)
    for m in result["moves"]:
        lines.append(
            f"{m['index']:>4} {(m['plan_id'] or '(' + m['source'] + ')')[:24]:<24} "
            f"{m['start_s']:9.3f} {m['end_s']:9.3f} {fmt(m[f'transient_peak_{u}'], '9.3f')} "
            f"{fmt(m[f'transient_rms_{u}'], '9.3f')} {fmt(m[f'residual_peak_{u}'], '9.4f')} "
            f"{fmt(m['settling_time_s'], '8.3f')} "
            f"{fmt(m.get(f'predicted_residual_peak_{u}'), '9.4f')} "
            f"{fmt(m.get(f'residual_minus_predicted_{u}'), '9.4f')}")
    lines.append(f"(peak, rms: during the move; residual: peak over the residual window; "
                 f"settle_s: after the move's end until |sway| <= "
                 f"{result['moves'][0]['settle_threshold']} "
                 f"{result['sway_unit']}; predicted: the plan's residual)")
    return "\n".join(lines)
