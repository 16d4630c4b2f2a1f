"""``robust-traj plan --shortest`` and ``compare --shortest U [--speed-max V]``: the
commands' part of the shortest move (``planning.shortest_move``, ``studies.shortest_study``)."""
from __future__ import annotations

from ..errors import InputError


def check_shortest_flags(args, kw) -> None:
    """InputError for ``plan --shortest`` with ``--tf`` or without ``--u-max`` (the
    shortest move's and the shortest range plan's)."""
    if args.tf is not None:
        raise InputError("--tf", "--shortest searches the duration: leave out --tf")
    if kw["u_max"] is None:
        raise InputError("--u-max", "--shortest needs a bound on |v| (--u-max U)")


def shortest_search(planner, plant, params, args, kw):
    """The shortest move of ``plan --shortest`` (planning.shortest_move): a failed search is
    reported as a failed plan with the search's status and message (no plan up to its
    longest refused duration; or the time limit: unknown)."""
    from ..planning.result import PlanResult
    from ..planning.shortest_move import shortest_plan

    check_shortest_flags(args, kw)
    search = shortest_plan(planner, plant, params, **kw)
    if search.plan is None:
        search.plan = PlanResult(False, search.message, plant.name, dict(params),
                                 kw["robust"], {}, kw["start"], kw["goal"], search.refused,
                                 status=search.status)
        search.duration = search.refused
    return search


def check_shortest_comparison(args) -> None:
    """InputError for ``compare``'s ``--shortest``/``--speed-max`` that cannot run: raised
    before the comparison's work starts."""
    if args.shortest is None:
        if args.speed_max is not None:
            raise InputError("--speed-max", "compare takes a speed bound with --shortest U")
    elif args.case not in ("crane", "beam"):
        raise InputError("--shortest", "the shortest moves are compared for crane and "
                         "beam (the shapers shape an acceleration)")


def shortest_comparison_of(args):
    """({"shortest": ...}, its markdown) of ``compare --shortest U``, or ({}, "")."""
    check_shortest_comparison(args)
    if args.shortest is None:
        return {}, ""
    from ..studies.shortest_study import shortest_comparison, shortest_markdown
    result = shortest_comparison(args.case, args.shortest, speed_max=args.speed_max)
    return {"shortest": result}, "\n" + shortest_markdown(result)
