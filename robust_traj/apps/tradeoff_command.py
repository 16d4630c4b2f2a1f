"""``robust-traj compare crane --tradeoff --u-max U [--points N] [--out DIR] [--json]``:
the shortest move per frequency band and strategy (``studies.tradeoff_study``)."""
from __future__ import annotations

import json
import sys

from ..errors import InputError, require


def check_tradeoff_flags(args) -> None:
    """InputError for what ``--tradeoff`` does not take; raised before any work starts."""
    if args.case != "crane":
        raise InputError("--tradeoff", f"the trade-off is for the crane, not {args.case}")
    if not args.u_max:
        raise InputError("--u-max", "--tradeoff needs the bound |v| <= U (--u-max U)")
    if len(args.u_max) != 1:
        raise InputError("--u-max", f"--tradeoff takes one bound, got {len(args.u_max)}")
    for flag, given in (("--shortest", args.shortest is not None),
                        ("--speed-max", args.speed_max is not None),
                        ("--range", bool(args.range)),
                        ("--residual-tol", args.residual_tol is not None)):
        if given:
            raise InputError(flag, f"--tradeoff does not take {flag} (its limit is 5 % of "
                                   "the unshaped move's residual, its bands fixed)")


def compare_tradeoff(args, json_safe) -> int:
    """Run the study; print its table (or the JSON with ``--json``) and with ``--out DIR``
    write tradeoff.json and tradeoff.png there."""
    check_tradeoff_flags(args)
    if args.out:
        require("matplotlib", "compare --out (its figure)")
    from ..studies.tradeoff_study import tradeoff, tradeoff_markdown, write_tradeoff_outputs
    try:
        result = tradeoff(args.u_max[0], points=args.points or 41,
                          progress=lambda text: print(text, file=sys.stderr, flush=True))
    except InputError as exc:
        flag = {"u_max": "--u-max", "points": "--points"}.get(exc.field, exc.field)
        raise type(exc)(flag, exc.message) from None
    files = write_tradeoff_outputs(result, args.out, json_safe) if args.out else []
    if args.json:
        print(json.dumps(json_safe(result), indent=2))
    else:
        print(tradeoff_markdown(result))
        if files:
            print(f"wrote {', '.join(files)}")
    return 0
