"""robust_traj: robust rest-to-rest motion planning for underactuated machines.

    import robust_traj as rt
    r = rt.plan("crane", robust=["L1"], tf=3.0)
    r.success, r.status, r.effort, r.at_time(1.2).position

The public names (``plan``, ``Plan``, ``Samples``, ``load_plan``, ``Status`` and the statuses, the
errors, ``__version__``) load on first use, so ``import robust_traj`` (and with it every
ROS node) imports nothing else.  docs/library.md is the reference.

Packages, from the bottom up (each imports only those below it; test/package/
test_layering.py holds it): ``native`` (compiling and loading C), ``measures`` (the
yardstick), ``models``, ``bvp`` (the collocation engine), ``planning`` (the optimal
control formulation and its planners), ``shaping``, ``trajectory``, ``simulation``,
``verified`` (planners that verify by re-simulation: the range plan), ``service``; beside
them ``bags`` and ``studies`` (offline); on top the ROS adapters (``ros``, the only ones
importing rclpy), the applications (``apps``) and the library's front door (``api``).
"""

_PUBLIC = {
    "plan": "robust_traj.api.library", "Plan": "robust_traj.api.library",
    "Samples": "robust_traj.api.library", "load_plan": "robust_traj.api.library",
    "Status": "robust_traj.status", "SUCCESS": "robust_traj.status",
    "INVALID_REQUEST": "robust_traj.status", "INFEASIBLE": "robust_traj.status",
    "NOT_CONVERGED": "robust_traj.status", "NOT_VERIFIED": "robust_traj.status",
    "TIME_LIMIT": "robust_traj.status",
    "InputError": "robust_traj.errors", "InfeasibleError": "robust_traj.errors",
    "PlanningError": "robust_traj.errors", "RobustTrajError": "robust_traj.errors",
}
__all__ = ["__version__", *_PUBLIC]


def _version() -> str:
    """The installed distribution's version, else package.xml's next to the source."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("robust_traj")
    except PackageNotFoundError:
        import re
        from pathlib import Path
        xml = Path(__file__).resolve().parent.parent / "package.xml"
        m = re.search(r"<version>\s*([^<\s]+)\s*</version>", xml.read_text())
        return m.group(1)


def __getattr__(name):
    """The public names, imported when first asked for (PEP 562)."""
    if name == "__version__":
        value = _version()
    elif name in _PUBLIC:
        import importlib
        value = getattr(importlib.import_module(_PUBLIC[name]), name)
    else:
        raise AttributeError(f"module 'robust_traj' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
