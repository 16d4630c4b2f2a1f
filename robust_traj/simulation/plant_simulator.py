"""A simulated plant that executes trajectories one after another: the ROS-free body of
the plant node.

The plant integrates its nonlinear model with the actuator lag (``stepper.FixedStepPlant``)
driven by the reference rebuilt from the received points (``trajectory.SampledReference``:
the quintic through positions, velocities and accelerations; a cubic spline of the torque
for a torque-driven plant).  Time advances in segments of at most ``step``: at rest one
step, during a move one trajectory interval, split into equal segments no longer than
``step`` when the points are further apart, so the sway is sampled (and published) on the
same time grid whatever the points' spacing.

Moves never overlap: a trajectory that arrives while a move or its residual window is
running is queued (at most ``queue_size``) and starts when the window ends, so every move
starts from the state the previous one left and every summary covers one whole move.  A
move's figures (``measures.sway``) are reported when its residual window ends.  ``reset``
puts the plant back at rest (an undamped crane never settles by itself).
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..models.base import Plant
from ..measures.sway import SwayAccumulator
from .stepper import FixedStepPlant, blocks
from ..trajectory.checks import (Limits, check_consistency, check_count, check_end_at_rest,
                                 check_limits)
from ..trajectory.rebuild import SampledReference
from ..trajectory.sampling import TrajectorySamples, acceleration_driven


START_TOLERANCE = 1e-3  # m or rad (and per s): how far a trajectory may start from the plant


@dataclass
class Move:
    reference: SampledReference
    plan_id: str
    end_position: float = float("nan")  # the actuated position the move ends at
    tag: object = None  # the caller's, returned with the finished move
    start: float = float("nan")
    monitors: dict = field(default_factory=dict)  # sway name -> SwayAccumulator
    segments: object = None  # iterator over the move's segments (``segments``)
    remaining: int = 0  # segments not stepped yet


@dataclass
class FinishedMove:
    """A move's figures for every sway measure of the plant."""

    plan_id: str
    figures: dict  # sway name -> MoveFigures
    end_state: np.ndarray | None = None  # the plant's state when the residual window ended
    tag: object = None  # ``submit``'s


def segments(ref: SampledReference, start: float, step: float):
    """(count, iterator) of the move's integration segments, in order: each trajectory
    interval ``[t_k, t_k+1]`` split into ``parts_k = ceil(h_k / step)`` equal pieces; the
    iterator yields ``(coefficients, length, s0, time after it)`` with ``s0`` the piece's
    start in the interval's local time."""
    t = ref.t
    h = np.diff(t)
    parts = np.maximum(1, np.ceil(h / step - 1e-9)).astype(int)

    def pieces():
        for k, (hk, n) in enumerate(zip(h.tolist(), parts.tolist())):
            c = ref.coefficients[k]
            piece = hk / n
            for j in range(n - 1):
                yield c, piece, j * piece, start + t[k] + (j + 1) * piece
            # the last piece lands exactly on the point's time (no round-off drift)
            yield c, piece, (n - 1) * piece, start + t[k + 1]
    return int(parts.sum()), pieces()


class PlantSimulator:
    def __init__(self, plant: Plant, pvals, window: float, step: float = 1e-3,
                 initial_position: float = 0.0, queue_size: int = 10,
                 start_tolerance: float = START_TOLERANCE, limits: Limits | None = None,
                 strict: bool = True):
        self.plant = plant
        self.pvals = np.asarray(pvals, float)
        self.stepper = FixedStepPlant(plant, self.pvals)
        self.window = float(window)
        self.step_length = float(step)
        if not self.step_length > 0.0:
            raise InputError("step", f"must be positive, got {step}")
        self.queue_size = int(queue_size)
        if self.queue_size < 1:
            raise InputError("queue_size", f"must be at least 1, got {queue_size}")
        self.start_tolerance = float(start_tolerance)
        if not self.start_tolerance > 0.0:
            raise InputError("start_tolerance", f"must be positive, got {start_tolerance}")
        self.limits = limits  # None: none
        self.strict = strict  # False: neither the end at rest nor the agreement checked
        self.t = 0.0
        self.x = plant.rest_state(initial_position, self.pvals)
        self.active: Move | None = None
        self.queue: deque[Move] = deque()
        self.use_effort = not acceleration_driven(plant)

    def warm_up(self):
        """Build the integrator's blocks (compiled once per plant structure and block
        size) for segments of ``step`` and of a hair longer (time stamps rounded to 1 ns
        make a 10 ms interval's 1 ms pieces need one substep more), without advancing the
        plant: else the first move compiles them while it runs, and lags."""
        m = self.stepper.substeps(self.step_length)
        for n in (m, m + 1):
            self.stepper._function(blocks(n)[1])

    def sways(self) -> dict:
        """Every sway output of the plant at the current state."""
        return {n: float(self.plant.sway_numeric(self.x, n, self.pvals))
                for n in self.plant.sways}

    @property
    def position(self) -> float:
        return float(self.x[self.plant.position_index])

    @property
    def busy(self) -> bool:
        return self.active is not None or bool(self.queue)

    @property
    def next_start(self) -> float:
        """The actuated position the next trajectory starts from: where the last queued
        (or the running) move ends, else where the plant is."""
        last = self.queue[-1] if self.queue else self.active
        return self.position if last is None else last.end_position

    def check(self, samples: TrajectorySamples) -> SampledReference:
        """The reference rebuilt from ``samples``; InputError unless they can be executed
        from where the plant will be: at most ``limits.max_points``, finite values,
        times from 0, the first point within ``start_tolerance`` of the plant's position
        at rest (|p0 - next_start| and |w0|: a drive asked to start elsewhere would
        jump), the last at rest (|w_N| within ``start_tolerance``, |a_N| within
        ``limits.end_tolerance``) and points that agree with each other
        (``checks.check_consistency``) unless not ``strict``, and, with ``limits``, the
        points and the reference between them within them."""
        limits = self.limits
        if limits is not None:
            check_count(len(samples.t), limits.max_points)
        if self.use_effort and samples.effort is None:
            raise InputError("trajectory", f"{self.plant.name} is torque-driven: every "
                                           f"point needs an effort")
        if not self.use_effort and samples.accelerations is None:
            raise InputError("trajectory", "every point needs position, velocity and "
                                           "acceleration")
        for name in ("t", "positions", "velocities", "accelerations", "effort"):
            values = getattr(samples, name)
            if values is None:
                continue
            bad = np.flatnonzero(~np.isfinite(np.asarray(values, float)))
            if bad.size:
                what = "time_from_start" if name == "t" else name
                raise InputError("trajectory", f"non-finite {what} at point {bad[0]}")
        if abs(samples.t[0]) > 1e-9:
            raise InputError("trajectory", f"must start at time_from_start 0, "
                                           f"not {samples.t[0]}")
        if len(samples.t) > 1 and not np.all(np.diff(samples.t) > 0):
            k = int(np.flatnonzero(np.diff(samples.t) <= 0)[0]) + 1
            raise InputError("trajectory", f"time_from_start must increase strictly "
                                           f"(point {k} at {samples.t[k]:g} s)")
        tol = self.start_tolerance
        if samples.positions is not None:
            start = self.next_start
            if abs(samples.positions[0] - start) > tol:
                raise InputError("trajectory", f"starts at {samples.positions[0]:g}, the "
                                               f"plant will be at {start:g} (more than "
                                               f"{tol:g} apart): a drive would jump")
        if samples.velocities is not None and abs(samples.velocities[0]) > tol:
            raise InputError("trajectory", f"starts with velocity {samples.velocities[0]:g},"
                                           f" the plant is at rest (tolerance {tol:g})")
        if self.strict:
            check_end_at_rest(samples, tol,
                              np.inf if limits is None else limits.end_tolerance)
        if self.strict and all(getattr(samples, n) is not None
                               for n in ("positions", "velocities", "accelerations")):
            check_consistency(samples)
        reference = SampledReference(samples, self.use_effort)
        if limits is not None:
            p = self.plant
            check_limits(samples, limits, reference, (
                p.position_unit, f"{p.position_unit}/s", f"{p.position_unit}/s^2",
                p.input_unit))
        return reference

    def submit(self, samples: TrajectorySamples, plan_id: str = "", tag=None) -> str:
        """Queue a trajectory; returns "started" or "queued (n ahead)".  InputError when the
        points cannot be executed (``check``) or the queue is full.  ``tag`` (anything)
        comes back in the move's FinishedMove."""
        reference = self.check(samples)
        if len(self.queue) >= self.queue_size:
            raise InputError("trajectory", f"queue full ({self.queue_size} waiting)")
        move = Move(reference, plan_id,
                    float(samples.positions[-1]) if samples.positions is not None
                    else self.next_start, tag)
        ahead = len(self.queue) + (self.active is not None)
        self.queue.append(move)
        if self.active is None:
            self._start_next()
            return "started"
        return f"queued ({ahead} ahead)"

    def reset(self, position: float) -> int:
        """Put the plant at rest at ``position``, dropping the running move and the queue
        (no summary for them); returns how many were dropped.  Time goes on."""
        dropped = len(self.queue) + (self.active is not None)
        self.queue.clear()
        self.active = None
        self.x = self.plant.rest_state(position, self.pvals)
        return dropped

    def _start_next(self):
        move = self.queue.popleft()
        move.start = self.t
        move.remaining, move.segments = segments(move.reference, move.start,
                                                 self.step_length)
        move.monitors = {n: SwayAccumulator(self.t, move.reference.end, self.window)
                         for n in self.plant.sways}
        self._record(move)
        self.active = move

    def _record(self, move: Move):
        for name, value in self.sways().items():
            move.monitors[name].add(self.t, value)

    def step(self) -> list[FinishedMove]:
        """Advance one segment; returns the moves whose residual window ended."""
        move = self.active
        if move is not None and move.remaining:
            c, h, s0, t_after = next(move.segments)
            self.x = self.stepper.advance(self.x, c, h, s0)
            move.remaining -= 1
            self.t = t_after
        else:
            self.x = self.stepper.advance(self.x, _REST, self.step_length)
            self.t += self.step_length
        if not np.all(np.isfinite(self.x)):
            raise FloatingPointError("the simulated state is no longer finite")
        if move is None:
            return []
        self._record(move)
        first = next(iter(move.monitors.values()))
        if move.remaining or not first.finished(self.t):
            return []
        return [self._finish(move)]

    def _finish(self, move: Move) -> FinishedMove:
        done = FinishedMove(move.plan_id, {n: m.figures() for n, m in move.monitors.items()},
                            self.x.copy(), move.tag)
        self.active = None
        if self.queue:
            self._start_next()
        return done

    def finish_move(self) -> FinishedMove:
        """Run the active move to the end of its residual window in one pass: the same
        segments, states and figures as calling ``step`` until it reports the move (the
        sways of all its states are computed at once and fed to the monitors together),
        in about a quarter of the time.  For offline predictions; a node streams with
        ``step``."""
        move = self.active
        if move is None:
            raise RuntimeError("no active move")
        advance, x = self.stepper.advance, self.x
        states, times = [], []
        for c, h, s0, t_after in move.segments:
            x = advance(x, c, h, s0)
            states.append(x)
            times.append(t_after)
        move.remaining = 0
        t = times[-1] if times else self.t
        first = next(iter(move.monitors.values()))
        rest = 0  # the steps at rest until the window ends, on step's float sums
        while not first.finished(t):
            t += self.step_length
            times.append(t)
            rest += 1
        X = np.vstack([np.array(states).reshape(-1, len(x)),
                       self.stepper.advance_at_rest(x, self.step_length, rest)]).T
        if rest:
            x = X[:, -1].copy()
        if not np.all(np.isfinite(X)):
            raise FloatingPointError("the simulated state is no longer finite")
        self.x, self.t = x, t
        tt = np.array(times)
        for name, monitor in move.monitors.items():
            monitor.add_many(tt, self.plant.sway_numeric(X, name, self.pvals))
        return self._finish(move)


_REST = np.zeros(4)  # the reference's cubic at rest


def execute(plant: Plant, pvals, samples: TrajectorySamples, window: float,
            start=None) -> FinishedMove:
    """The figures of every sway measure (``figures``: name -> MoveFigures) and the end
    state when a plant with parameters ``pvals``, at rest at ``start`` (default: the
    first point's position), executes ``samples`` and is watched for ``window`` s after
    the move: exactly what the plant node measures.  The points are not checked for an
    end at rest or agreement (``strict``): the verification gate judges where the
    re-simulated move ends, with its figures."""
    x0 = samples.positions[0] if start is None and samples.positions is not None else \
        (start or 0.0)
    sim = PlantSimulator(plant, pvals, window, initial_position=x0, strict=False)
    sim.submit(samples)
    return sim.finish_move()
