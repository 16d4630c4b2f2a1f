"""Which robust end conditions a request can have: each uncertain parameter's block is
kept, dropped as redundant or refused, decided on the linearised augmented system at the
request's parameter values (``linearised``), before anything is built."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InfeasibleError, InputError
from ..models.base import Plant
from .linearised import Linearised, linearise


@dataclass
class RobustEnds:
    """What a set of uncertain parameters asks of the end of a move.

    ``requested``: the parameters named, in the request's order; ``planned``: those whose
    end conditions are kept (in the plant's parameter order, so that every request with
    the same kept set shares one problem structure); ``redundant``: the others, each
    adding no independent end condition to those before it (to first order a plan robust
    to the kept ones is robust to them too); ``conditions``: the number of independent end
    conditions each requested parameter adds, in order; ``linear``: the linearised
    system of the planned set."""

    requested: tuple
    planned: tuple
    redundant: tuple
    conditions: dict
    linear: Linearised
    distance_state: np.ndarray
    _peaks: dict = field(default_factory=dict, repr=False)
    # a moving start: the augmented start state (of ``linear.aug``) minus the rest state
    # at the start position, true units (None: from rest)
    initial: np.ndarray | None = None

    def min_peak(self, tf: float):
        """``Linearised.min_peak`` of this move in ``tf`` (memoised)."""
        key = float(tf)
        if key not in self._peaks:
            self._peaks[key] = self.linear.min_peak(self.distance_state, key,
                                                    initial=self.initial)
        return self._peaks[key]

    def min_peak_within_speed(self, tf: float, speed_max: float) -> float:
        """``Linearised.min_peak_within_speed`` of this move in ``tf`` (memoised)."""
        key = ("speed", float(tf), float(speed_max))
        if key not in self._peaks:
            self._peaks[key] = self.linear.min_peak_within_speed(self.distance_state,
                                                                 float(tf), float(speed_max))
        return self._peaks[key]

    def min_energy_peak(self, tf: float) -> float:
        """``Linearised.min_energy_peak`` of this move in ``tf`` (memoised)."""
        key = ("energy", float(tf))
        if key not in self._peaks:
            self._peaks[key] = self.linear.min_energy_peak(self.distance_state, float(tf),
                                                           initial=self.initial)
        return self._peaks[key]

    def note(self) -> str:
        """The redundant parameters in words ("" when there are none)."""
        if not self.redundant:
            return ""
        one = len(self.redundant) == 1
        it, its = ("it", "its") if one else ("them", "their")
        head = (f"{', '.join(self.redundant)} {'is' if one else 'are'} redundant: to first "
                f"order {its} end conditions follow from ")
        if self.planned:
            kept = ", ".join(self.planned)
            return head + f"those of {kept}, so a plan robust to {kept} is robust to {it} too"
        return head + f"the rest-to-rest ones, so every rest-to-rest plan is robust to {it}"


def position_text(position) -> str:
    """A rest position in words: ``0.3``, or ``(0.3, 0.47)`` for one value per actuated
    coordinate."""
    values = np.atleast_1d(np.asarray(position, float))
    if values.size == 1:
        return f"{float(values[0]):g}"
    return "(" + ", ".join(f"{float(x):g}" for x in values) + ")"


def _combination(w, value, lin: Linearised) -> str:
    """``w . S(tf) = value`` in words, e.g. "dq1/dJ1 + dq2/dJ1 = 0.1"."""
    labels = lin.aug.labels()[lin.aug.plant.n_states:]
    first = next(c for c in w if abs(c) > 1e-6)
    if first < 0:
        w, value = -w, -value
    out = ""
    for label, c in zip(labels, w):
        if abs(c) <= 1e-6:
            continue
        mag = "" if abs(abs(c) - 1) < 1e-9 else f"{abs(c):.3g} "
        out += (" - " if c < 0 else " + ") if out else ("-" if c < 0 else "")
        out += mag + label
    return f"{out} = {value:.4g}"


def robust_end_conditions(plant: Plant, robust, pvals, start: float = 0.0,
                          goal: float = 1.0, start_state=None, tf=None) -> RobustEnds:
    """Decide, before any solve, what robustness to ``robust`` asks at the end of the
    move ``start -> goal``, on the augmented system linearised at rest at the request's
    parameter values ``pvals`` (``Linearised``).

    Parameters are taken in order; each one's sensitivity block is added to those kept
    so far and the reachable subspace recomputed:

    * if the wanted end point (rest at the goal, every sensitivity zero) leaves the
      reachable subspace, no input can meet the parameter's end conditions (the
      torque-driven joint's J1: ``J1 S_q1 + J2 S_q2 = -(q1 - q1(0))`` whatever the
      torque): InputError naming the parameter and the combination that stays fixed;
    * if the subspace does not grow, the parameter's end conditions are implied by the
      others' to first order: it is ``redundant`` and dropped from the planned set (the
      crane's L2 after L1: a frequency error needs the same correction whichever
      parameter causes it; m2 after m1, which enter only through m2 / (m1 + m2));
    * otherwise it is kept, with as many independent conditions as the subspace grew.

    From a moving ``start_state`` (``start_state.StartState`` at ``start``) the same
    decisions hold (the reachable subspace does not depend on the start), and ``initial``
    holds its augmented state for the bound estimates.

    A plant whose dynamics depend on where its actuated coordinates are
    (``Plant.position_dependent``, the hoist) is linearised along a reference move in
    ``tf`` instead (``linearised_along``): at rest at the start it would be another
    plant (the hoist's a pendulum of constant length).
    """
    robust = tuple(robust or ())
    if len(set(robust)) != len(robust):
        raise InputError("robust", f"parameters named twice: {list(robust)}")
    for name in robust:
        plant.parameter(name)
    pvals = np.asarray(pvals, float)
    distance = plant.rest_state(goal, pvals) - plant.rest_state(start, pvals)
    order = plant.parameter_names.index
    if plant.position_dependent:
        from .linearised_along import linearise_along

        if tf is None:
            raise InputError("duration", f"the {plant.name}'s end conditions are decided "
                                         "along the move: its duration is needed")
        lin_of = lambda trial: linearise_along(plant, pvals, start, goal, tf, trial)  # noqa: E731
    else:
        lin_of = lambda trial: linearise(plant, pvals, start, trial)  # noqa: E731
    current = lin_of(())
    kept, redundant, conditions = [], [], {}
    for name in robust:
        # alone first, so that the reason names this parameter's own sensitivities
        for trial in dict.fromkeys(((name,), tuple(sorted(kept + [name], key=order)))):
            lin = lin_of(trial)
            miss = lin.unreachable(distance)
            if miss is not None:
                others = f" together with {', '.join(kept)}" if len(trial) > 1 else ""
                raise InfeasibleError(
                    "robust", f"no plan can be robust to {name}{others}: to "
                    f"first order every rest-to-rest move of the {plant.name} "
                    f"from {position_text(start)} to {position_text(goal)}, whatever its "
                    f"input and "
                    f"duration, ends with {_combination(*miss, lin)}, not 0")
        conditions[name] = lin.rank - current.rank
        if conditions[name] <= 0:
            conditions[name] = 0
            redundant.append(name)
        else:
            kept.append(name)
            current = lin
    planned = tuple(sorted(kept, key=order))
    initial = None
    if start_state is not None:
        initial = start_state.augmented(current.aug)
        initial[:plant.n_states] -= plant.rest_state(start, pvals)
    return RobustEnds(robust, planned, tuple(redundant), conditions, current, distance,
                      initial=initial)
