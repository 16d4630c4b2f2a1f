"""``robust-traj compare hoist [--u-max U [U_H]] [--out DIR] [--json]``: the hoist's
comparison of the shaper strategies with the robust plan (``studies.hoist_study``)."""
from __future__ import annotations

import json

from ..errors import InputError, require


def check_compare_flags(args) -> None:
    """InputError for the flags of ``compare`` the hoist's comparison does not take, and
    for ``--u-max`` given to another case; raised before any work starts."""
    if args.case != "hoist":
        if args.u_max is not None:
            raise InputError("--u-max", "compare takes --u-max for the hoist and with "
                             "--tradeoff only (the other cases' bounds: --shortest U)")
        return
    for flag, given in (("--points", args.points is not None),
                        ("--shortest", args.shortest is not None),
                        ("--speed-max", args.speed_max is not None),
                        ("--range", bool(args.range)),
                        ("--residual-tol", args.residual_tol is not None),
                        ("--tradeoff", getattr(args, "tradeoff", False))):
        if given:
            raise InputError(flag, f"compare hoist does not take {flag}: it compares the "
                             "shapers and the robust plan under the bounds --u-max")
    if len(args.u_max or ()) > 2:
        raise InputError("--u-max", f"compare hoist takes one bound for both drives or "
                         f"two (cart, cable), got {len(args.u_max)}")


def compare_hoist(args, json_safe) -> int:
    """Run the comparison; print its table (or ``{"rows": [...]}`` with ``--json``) and
    with ``--out DIR`` write hoist_comparison.md, .json and .png there."""
    check_compare_flags(args)
    if args.out:
        require("matplotlib", "compare --out (its figure)")
    from ..studies.hoist_study import HoistComparison
    cmp = HoistComparison(u_max=args.u_max).run()
    rows = cmp.rows()
    text = cmp.markdown()
    if args.out:
        from pathlib import Path
        from ..studies.plots import hoist_figure
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "hoist_comparison.md").write_text(text)
        (out / "hoist_comparison.json").write_text(json.dumps(json_safe({"rows": rows}),
                                                              indent=2) + "\n")
        hoist_figure(cmp, out)
    if args.json:
        print(json.dumps(json_safe({"rows": rows}), indent=2))
    else:
        print(text)
        if args.out:
            print(f"wrote {args.out}/hoist_comparison.md, hoist_comparison.json and "
                  "hoist_comparison.png")
    return 0
