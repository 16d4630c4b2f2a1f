"""A plan on disk: ``save_plan(plan, path)`` and ``load_plan(path)``, JSON, no pickle.

The file holds everything a later re-plan, a warm start and sampling need: the request
(plant, parameters, robust set, options, start, goal, duration), the outcome (status,
message, diagnostics, figures), the nodes and reference (t, v, states, the state nodes
the state spline is built from, the reference's coefficients and breakpoints, the
augmented nodes and the rows of the sensitivities, the costates), the solver's solution
(s, Y) and problem key (warm starts), and the state the plan started from.  Arrays are
lists of floats written at ``repr`` precision, so a loaded plan gives bit-identical
floats: the same reference, states, interpolants and samples, and a re-plan from it is
the same to the last bit as the re-plan from the plan in memory.

**The start state of a re-plan.**  The file keeps the start state's ``x``, the
sensitivities it carried, its reference and switch time, but not the plan it came from
(the chain of sources is not saved).  A sensitivity the start state did not carry could
be integrated along that source only; on a loaded start state asking for one raises
``InputError`` (field ``from_plan``) saying so.  A measured start (or one at rest) has
zero sensitivities for every parameter, loaded or not.  A re-plan from a loaded plan
at a time ``t_s`` is unaffected for the sensitivities the loaded plan carried (they come
from its own augmented nodes); asking for another one integrates it along the loaded
plan from its start state, which is possible when that start is at rest or measured.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
from scipy.interpolate import PPoly

from ..errors import InputError
from ..models.base import Plant
from ..status import SUCCESS, Status
from .result import PlanDiagnostics, PlanResult
from .start_state import StartState

FORMAT = "robust_traj.plan"
VERSION = 1


# ---------------------------------------------------------------------- encoding
def _array(a):
    """A numpy array (or None) as nested lists of Python floats (exact under repr)."""
    return None if a is None else np.asarray(a, float).tolist()


def _unarray(a):
    return None if a is None else np.array(a, dtype=float)


def _plain(obj):
    """Tuples as lists, numpy scalars as Python numbers, recursively."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Status):
        return obj.value
    return obj


def _tuples(obj):
    """Lists as tuples, recursively (a problem key, the continuation's steps)."""
    if isinstance(obj, list):
        return tuple(_tuples(v) for v in obj)
    return obj


def _ppoly(p: PPoly | None):
    return None if p is None else {"c": _array(p.c), "x": _array(p.x),
                                   "extrapolate": _plain(p.extrapolate)}


def _unppoly(d):
    if d is None:
        return None
    return PPoly(_unarray(d["c"]), _unarray(d["x"]), extrapolate=d["extrapolate"])


def _nodes(nodes):
    """(t, X, X', X'' or None) of a Hermite interpolant."""
    return None if nodes is None else [_array(a) for a in nodes]


def _unnodes(d):
    return None if d is None else tuple(_unarray(a) for a in d)


def _start_state(st: StartState | None):
    if st is None:
        return None
    kind = "measured" if st.source is None and st.switch_time is None else "from_plan"
    return {"kind": kind, "x": _array(st.x),
            "sensitivities": {k: _array(st.sensitivity(k)) for k in st.carried},
            "reference": st.reference, "switch_time": st.switch_time}


class LoadedStartState(StartState):
    """A start state read from a plan file: its plant state, carried sensitivities,
    reference and switch time.  The plan it came from is not saved, so a sensitivity it
    did not carry cannot be integrated: asking for one raises ``InputError``."""

    def __init__(self, plant, x, sensitivities, reference, switch_time, kind):
        super().__init__(plant, x, sensitivities, reference, switch_time, None)
        self.kind = kind

    def sensitivity(self, name: str) -> np.ndarray:
        out = self._sensitivities.get(name)
        if out is not None:
            return out
        if self.kind == "measured":
            return np.zeros(self.plant.n_states)
        carried = ", ".join(self.carried) or "none"
        raise InputError("from_plan", f"the loaded plan started {self.switch_time:g} s "
                                      f"into another plan, which the plan file does not "
                                      f"hold: its start's sensitivity to {name} is not "
                                      f"known (it carried: {carried}); re-plan robust to "
                                      f"the carried parameters only")


def _unstart_state(plant: Plant, d):
    if d is None:
        return None
    return LoadedStartState(plant, _unarray(d["x"]),
                            {k: _unarray(v) for k, v in d["sensitivities"].items()},
                            d["reference"], d["switch_time"], d["kind"])


# ---------------------------------------------------------------------- save / load
_SCALARS = ("success", "message", "plant_name", "start", "goal", "duration", "cost",
            "effort", "solve_time_s", "mesh_nodes", "newton_iterations", "refinements",
            "max_error", "input_unit")


def plan_to_dict(plan: PlanResult) -> dict:
    """The JSON-ready content of a plan file (``save_plan``)."""
    if not isinstance(plan, PlanResult):
        raise InputError("plan", f"must be a planner's PlanResult, got {type(plan).__name__}")
    if not plan.success:
        raise InputError("plan", f"a failed plan ({plan.status}) is not saved: "
                                 f"{plan.message}")
    state_nodes = plan.state_nodes
    out = {"format": FORMAT, "version": VERSION,
           **{k: _plain(getattr(plan, k)) for k in _SCALARS},
           "status": _plain(plan.status), "parameters": _plain(plan.parameters),
           "robust": list(plan.robust), "options": _plain(plan.options),
           "state_names": list(plan.state_names),
           "plant_structure": _plain(plan.key[0]) if plan.key else None,
           "t": _array(plan.t), "v": _array(plan.v), "states": _array(plan.states),
           "sensitivities": {k: _array(v) for k, v in plan.sensitivities.items()},
           "costates": _array(plan.costates),
           "continuation": _plain(plan.continuation),
           "state_nodes": _nodes(state_nodes),
           # a spline set directly (no nodes): its coefficients
           "state_spline": None if state_nodes is not None else _ppoly(plan.state_spline),
           "v_poly": _ppoly(plan.v_poly),
           "augmented_nodes": _nodes(plan.augmented_nodes),
           "sensitivity_rows": {k: [int(i) for i in v]
                                for k, v in plan.sensitivity_rows.items()},
           "solution": None if plan.solution is None else
           [_array(plan.solution[0]), _array(plan.solution[1])],
           "key": _plain(plan.key),
           "diagnostics": _plain(plan.diagnostics.summary()),
           "start_state": _start_state(plan.start_state)}
    return out


def save_plan(plan: PlanResult, path) -> None:
    """Write the successful ``plan`` to ``path`` as JSON (module docstring); InputError
    naming ``plan`` for a failed plan or one that is not a ``PlanResult``."""
    data = plan_to_dict(plan)
    tmp = f"{os.fspath(path)}.tmp{os.getpid()}"
    with open(tmp, "w") as fh:
        json.dump(data, fh, allow_nan=True)
    os.replace(tmp, path)


def _read(path) -> dict:
    try:
        with open(path) as fh:
            data = json.load(fh)
    except OSError as exc:
        raise InputError("plan_file", f"cannot read {os.fspath(path)!r}: "
                                      f"{exc.strerror or exc}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError("plan_file", f"{os.fspath(path)!r} is not a plan file (not "
                                      f"JSON: {exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError("plan_file", f"{os.fspath(path)!r} is not a plan file (no "
                                      f"\"format\": \"{FORMAT}\")")
    if data.get("version") != VERSION:
        raise InputError("plan_file", f"{os.fspath(path)!r} is a plan file of version "
                                      f"{data.get('version')!r}; this robust_traj reads "
                                      f"version {VERSION}")
    if data.get("success") is not True or data.get("status") != SUCCESS.value:
        raise InputError("plan_file", f"{os.fspath(path)!r} holds a failed plan "
                                      f"({data.get('status')}): "
                                      f"{str(data.get('message'))[:200]}")
    return data


def _plant_of(data: dict, plant: Plant | None, path) -> Plant:
    """The plant of the file: ``plant`` checked against it, or the model of that name
    with its default options when their structure is the file's."""
    name = data["plant_name"]
    structure = _tuples(data.get("plant_structure"))
    if plant is None:
        from ..models import MODELS, make_plant
        if name not in MODELS:
            raise InputError("plant", f"{os.fspath(path)!r} is a plan of the {name}: "
                                      f"pass its plant to load it")
        plant = make_plant(name)
    if plant.name != name or (structure is not None and plant.structure != structure):
        raise InputError("plant", f"{os.fspath(path)!r} is a plan of the {name} "
                                  f"{structure}, not of the {plant.name} "
                                  f"{plant.structure}")
    return plant


def plan_from_dict(data: dict, plant: Plant | None = None, path="<plan>") -> PlanResult:
    """The ``PlanResult`` of the content ``data`` of a plan file (``load_plan``)."""
    plant = _plant_of(data, plant, path)
    diag = dict(data["diagnostics"])
    for k in ("redundant", "robust_planned", "notes"):
        diag[k] = tuple(diag[k])
    solution = data["solution"]
    plan = PlanResult(
        **{k: data[k] for k in _SCALARS}, parameters=dict(data["parameters"]),
        robust=tuple(data["robust"]), options=dict(data["options"]),
        t=_unarray(data["t"]), v=_unarray(data["v"]), states=_unarray(data["states"]),
        sensitivities={k: _unarray(v) for k, v in data["sensitivities"].items()},
        costates=_unarray(data["costates"]),
        continuation=[tuple(s) for s in data["continuation"]],
        state_names=tuple(data["state_names"]), status=Status(data["status"]),
        state_nodes=_unnodes(data["state_nodes"]), v_poly=_unppoly(data["v_poly"]),
        solution=None if solution is None else (_unarray(solution[0]),
                                                _unarray(solution[1])),
        key=_tuples(data["key"]), diagnostics=PlanDiagnostics(**diag),
        start_state=_unstart_state(plant, data["start_state"]),
        augmented_nodes=_unnodes(data["augmented_nodes"]),
        sensitivity_rows={k: list(v) for k, v in data["sensitivity_rows"].items()})
    if data["state_spline"] is not None:
        plan.state_spline = _unppoly(data["state_spline"])
    if not math.isfinite(plan.duration) or plan.duration <= 0:
        raise InputError("plan_file", f"{os.fspath(path)!r}: duration {plan.duration!r}")
    return plan


def load_plan(path, plant: Plant | None = None) -> PlanResult:
    """The plan saved in ``path`` by ``save_plan``, bit-identical.  ``plant``: the plant
    it is of (default: the model of the file's plant name with its default options;
    InputError naming ``plant`` when it is not the file's).  InputError naming
    ``plan_file`` for a file that is not a plan file, of another version, or of a failed
    plan."""
    data = _read(path)
    try:
        return plan_from_dict(data, plant, path)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError("plan_file", f"{os.fspath(path)!r} is a damaged plan file "
                                      f"({type(exc).__name__}: {exc})") from None
