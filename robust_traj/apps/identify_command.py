"""``robust-traj identify BAG --scenario S --parameter NAME``: a parameter identified from
the residual windows of a recorded run, and the ``--robust-range`` that covers it
(``bags.identify``)."""
from __future__ import annotations

import json
from functools import partial


def format_identify(r: dict) -> str:
    """The text report of ``identify_bag``'s result."""
    u, name = r["unit"], r["parameter"]
    f = 1e3 if r["sway_unit"] in ("m", "rad") else 1.0
    su = {"m": "mm", "rad": "mrad"}.get(r["sway_unit"], r["sway_unit"])
    lines = [f"{r['bag']}: {r['scenario']}, {name} from the '{r['sway_measure']}' sway of "
             f"{r['windows_used']} of {len(r['windows'])} residual window(s)"]
    for w in r["windows"]:
        head = (f"  window {w['index']} ({w['plan_id'] or 'no plan id'}, "
                f"{w['start_s']:.2f}-{w['end_s']:.2f} s, {w['samples']} samples, peak "
                f"{w['peak'] * f:.4g} {su})")
        if not w["used"]:
            lines.append(f"{head}: not used, {w['reason']}")
            continue
        modes = ", ".join(f"{m['omega_rad_s']:.5f} +- {m['omega_sigma_rad_s']:.2g} rad/s "
                          f"(zeta {m['zeta']:.2g} +- {m['zeta_sigma']:.2g}"
                          + (f"; amplitude shift {m['amplitude_shift']:.2g}"
                             if m.get("amplitude_shift") else "") + ")"
                          for m in w["modes"])
        lines.append(f"{head}: {modes}")
    model = ", ".join(f"{w:.5f}" for w in r["model_omega_rad_s"])
    if r.get("position") is not None:
        lines.append(f"  modes linearised at rest at {r['position']} (--position)")
    nominal = ", ".join(f"{w:.5f}" for w in r["model_omega_nominal_rad_s"])
    rng = r["range"]
    lines += [
        f"  {name} = {r['estimate']:.6g} +- {r['sigma']:.2g} {u} ({r['ratio_to_nominal']:.4f} x "
        f"the scenario's {r['nominal']:g} {u}; relative sigma {r['relative_sigma']:.2g}"
        + (f", Birge ratio {r['birge_ratio']:.3g}" if r["birge_ratio"] > 1 else "") + ")",
        f"  model modes at the estimate: {model} rad/s (at the nominal: {nominal})",
        "  damping ratios: " + ", ".join(f"mode {d['mode']} {d['zeta']:.2g} +- "
                                          f"{d['zeta_sigma']:.2g}" for d in r["damping"]),
        f"  {rng['coverage_sigmas']:g} sigma: {rng['low']:.6g} to {rng['high']:.6g} {u}",
        f"  covering range: --robust-range {r['robust_range']} (about the nominal)"
        + ("  [beyond what a range plan takes: REL < 1]"
           if rng["relative_about_nominal"] >= 1 else ""),
        f"  or, on the identified plant: {r['robust_range_about_estimate']}"]
    d = r.get("damping_parameters")
    if d:
        lines.append("  damping of the model: " + ", ".join(
            f"{k} = {v:.4g} +- {d['sigma'][k]:.2g}" for k, v in d["values"].items())
            + f" (modes' zeta {', '.join(f'{z:.3g}' for z in d['model_zeta'])}"
            + (f"; the ratios cannot all be met, mismatch {d['mismatch']:.2g}"
               if d["mismatch"] > 1e-6 else "") + f"): {d['set']}")
    if r["at_bound"]:
        lines.append(f"  warning: the estimate is at the bound of {name}'s physical range")
    return "\n".join(lines)


def cmd_identify(args, json_safe, parse_set) -> int:
    """``json_safe`` and ``parse_set``: the command line's (``apps.cli``)."""
    from ..bags.identify import identify_bag

    result = identify_bag(args.bag, args.scenario, args.parameter,
                          set_values=parse_set(args.set), topics=args.topics, sway=args.sway,
                          window=args.window, min_peak=args.min_peak, modes=args.modes,
                          coverage=args.coverage, position=args.position)
    print(json.dumps(json_safe(result), indent=2) if args.json else format_identify(result))
    return 0


def add_identify_parser(sub, json_safe, parse_set):
    p = sub.add_parser("identify", help="a parameter from the residual sway of a recorded "
                                        "ROS 2 bag, and the --robust-range that covers it")
    p.add_argument("bag", help="bag directory (metadata.yaml) or .mcap / .db3 file")
    p.add_argument("--scenario", required=True, help="the scenario the plant is of (crane, "
                   "beam, beam5, joint, hoist, or a scenario file)")
    p.add_argument("--parameter", required=True, metavar="NAME",
                   help="the parameter to identify (crane: L1; beam: m_p, L, ...; joint: k; "
                        "hoist: L2, dL)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="a known value of another parameter (default: the scenario's)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--topics", nargs="+", metavar="TOPIC",
                   help="use only these topics (default: found by message type)")
    p.add_argument("--sway", metavar="NAME", help="sway measure (default: the summaries')")
    p.add_argument("--window", type=float, help="residual window, s (default: the "
                   "summary's or plan's, else 3)")
    p.add_argument("--min-peak", type=float, metavar="X", help="least peak of a window "
                   "fitted, in the sway's unit (default 5e-5: 0.05 mm)")
    p.add_argument("--modes", type=int, metavar="K", help="fit the lowest K modes "
                   "(default: all of the model's)")
    p.add_argument("--coverage", type=float, default=3.0, metavar="N",
                   help="standard errors each side the range covers (default 3)")
    p.add_argument("--position", type=float, nargs="+", metavar="X",
                   help="where the residual windows are at rest, one number per joint, for a "
                        "plant whose modes depend on it (the hoist: cart and cable length; "
                        "default the scenario's goal)")
    p.set_defaults(func=partial(cmd_identify, json_safe=json_safe, parse_set=parse_set))
