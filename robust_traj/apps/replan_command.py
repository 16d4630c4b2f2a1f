"""``robust-traj plan --from FILE --at T_S`` and ``--start-state NAME=VALUE,...``: the
command's part of a re-plan (``planning.start_state``, ``planning.plan_file``); the
figures of the whole move are ``verified.replan_check``'s.
"""
from __future__ import annotations

from ..errors import InputError


def parse_start_state(text: str):
    """(names, values) of ``--start-state NAME=VALUE,...``."""
    names, values = [], []
    for item in (p.strip() for p in text.split(",")):
        if not item:
            continue
        if "=" not in item:
            raise InputError("--start-state", f"expected NAME=VALUE,..., got {item!r}")
        name, value = item.split("=", 1)
        try:
            values.append(float(value))
        except ValueError:
            raise InputError("--start-state", f"{name.strip()}: the value must be a "
                                              f"number, got {value!r}") from None
        names.append(name.strip())
    return names, values


def check_replan_flags(args) -> None:
    """InputError for flags a re-plan does not take, before any work."""
    moving = args.from_file is not None or args.start_state is not None
    if args.from_file is not None and args.start_state is not None:
        raise InputError("--start-state", "a re-plan starts from --from's plan or from a "
                         "measured --start-state, not both")
    if args.at is not None and args.from_file is None:
        raise InputError("--at", "--at is the time in the plan of --from FILE: give --from")
    if args.from_file is not None and args.at is None:
        raise InputError("--at", "--from needs --at T_S: the time in that plan to "
                         "re-plan from")
    if not moving:
        return
    flag = "--from" if args.from_file is not None else "--start-state"
    if args.start is not None:
        raise InputError("--start", f"a re-plan starts where {flag} says: leave out --start")


def start_state_of(args, plant, params):
    """(StartState, source PlanResult or None, parameters) of the re-plan flags; the
    parameters default to the source plan's, ``--set`` over them."""
    from ..planning.plan_file import load_plan
    from ..planning.start_state import StartState

    if args.start_state is not None:
        names, values = parse_start_state(args.start_state)
        try:
            return StartState.measured(plant, names, values), None, params
        except InputError as exc:
            raise InputError("--start-state", str(exc).split(": ", 1)[-1]) from None
    try:
        source = load_plan(args.from_file, plant)
    except InputError as exc:
        raise InputError("--from", str(exc).split(": ", 1)[-1]) from None
    if not 0.0 <= args.at <= source.duration:
        raise InputError("--at", f"{args.at:g} s is outside the plan of {args.from_file}, "
                         f"which lasts {source.duration:g} s (0 <= --at <= "
                         f"{source.duration:g})")
    merged = {**source.parameters, **args.overrides}
    return StartState.from_plan(plant, source, args.at), source, merged

