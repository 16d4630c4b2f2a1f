"""A whole move as the plant node executes it: a trajectory and the ones that replaced it,
each cut at its switch (``Piece``), from rest or from a measured state.  What the
service predicts and its gate judges for a re-plan (``service.motion``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..measures.sway import sway_figures
from ..models.base import Plant
from ..trajectory.rebuild import SampledReference
from ..trajectory.sampling import TrajectorySamples, acceleration_driven
from .plant_simulator import FinishedMove, PlantSimulator, execute
from .simulate import simulate_compiled


@dataclass(frozen=True)
class Piece:
    """One trajectory of a whole move: ``samples`` executed for ``until`` s after their
    start, then replaced (None: to their end)."""

    samples: TrajectorySamples
    until: float | None = None


def execute_move(plant: Plant, pvals, pieces, window: float, start=None,
                 origin=None) -> FinishedMove:
    """What the plant node measures executing the whole move ``pieces`` (``Piece``s, each
    replaced by the next after its ``until`` s): from rest at ``start`` (default the first
    point's position; ``plant_simulator.execute`` for one piece, else the first piece
    submitted and each next one spliced in by ``PlantSimulator.replace``, as
    ``execute_spliced`` does for two), or from the measured state ``origin``
    (``execute_from_state``)."""
    if origin is not None:
        return execute_from_state(plant, pvals, pieces, window, origin)
    if len(pieces) == 1:
        return execute(plant, pvals, pieces[0].samples, window, start)
    first = pieces[0].samples
    sim = PlantSimulator(plant, pvals, window, initial_position=first.positions[0]
                         if start is None else start, strict=False)
    sim.submit(first)
    switch = sim.t
    for before, piece in zip(pieces, pieces[1:]):
        switch += before.until
        sim.replace(piece.samples, switch)
    return sim.finish_move()


def execute_from_state(plant: Plant, pvals, pieces, window: float, x0,
                       dt: float = 1e-3) -> FinishedMove:
    """The whole move ``pieces`` from the state ``x0``: the plant simulator starts only
    from rest, so this integrates the same rebuilt reference (``SampledReference``: the
    points' quintic, or the torque's spline) from ``x0`` with ``simulate_compiled`` (fixed
    DOP853 steps, output every ``dt``, the points' times as breakpoints) and measures
    the sway as the plant does (``measures.sway``)."""
    use_effort = not acceleration_driven(plant)
    parts, offset = [], 0.0
    for piece in pieces:
        ref = SampledReference(piece.samples, use_effort)
        length = ref.end if piece.until is None else float(piece.until)
        parts.append((offset, offset + length, ref))
        offset += length

    def reference(t):
        t = np.asarray(t, float)
        out = np.zeros(t.shape)
        for a, b, ref in parts:
            inside = (t >= a) & (t < b) if b < offset else (t >= a) & (t <= b)
            out[inside] = ref(t[inside] - a)
        return out
    breaks = np.unique(np.concatenate([a + ref.t[ref.t <= b - a] for a, b, ref in parts]))
    sim = simulate_compiled(plant, pvals, reference, offset, offset + window, x0, dt, breaks)
    figures = {name: sway_figures(sim.t, plant.sway_numeric(sim.x.T, name, pvals), offset,
                                  window) for name in plant.sways}
    return FinishedMove("", figures, np.array(sim.x[-1], float))


