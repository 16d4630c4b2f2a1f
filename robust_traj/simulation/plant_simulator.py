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

Every refusal (``check``, ``submit``, ``replace``) is a ``trajectory.refusals.Refusal``
whose ``code`` says why: ``INVALID`` (too many points, missing or non-finite values,
times not strictly increasing from 0), ``START_MISMATCH`` (the first point not at rest
where the plant will be), ``NOT_AT_REST``, ``INCONSISTENT``, ``LIMIT``, ``QUEUE_FULL``,
and for a replacement ``LATE`` and ``NOT_JOINING``.

Replacement (``replace``, as ros2_control's joint_trajectory_controller does with a
trajectory that arrives mid-move): the running move is executed up to ``switch_time``
(simulation time, ``t``); from there the new trajectory's points, their time_from_start
counted from the switch, drive the plant, and the running move's tail is dropped.  The
segment iterator is cut exactly at the switch (the piece containing it ends there) and
continues with the new reference's pieces, so the state carries over unchanged and no
piece is stepped twice.  It is refused ``NOT_JOINING`` when no move runs, when
``replaces`` names another plan than the running one, when moves are queued behind the
running one, when the switch is not inside the running move (at or after its end: send
a new move instead; before a switch already accepted), or when the new first point's
position or velocity differs from the running reference's at the switch by more than
``start_tolerance``; ``LATE`` when the plant has passed ``switch_time``.  The new points
get the checks of ``submit`` (end at rest, consistency, limits, count, finite values)
except the first point's rest at ``next_start``.

Continuity: for the acceleration-driven plants (crane, beam) the points' positions and
velocities are the reference ``p_ref = y + tau y'``, ``w_ref = y' + tau a`` of the lagged
drive (``trajectory.sampling``), so matching ``w_ref`` within ``start_tolerance`` also
matches the drive's acceleration ``a`` within ``start_tolerance / tau``; the reference
acceleration (the points' accelerations) may step at the switch, as it does at the start
of every move from rest, while the drive's acceleration stays continuous through its lag.
For the torque-driven joint the positions and velocities compared are the motor
coordinate's (the points'); the torque may step.

One move, spliced: the move's sway monitors keep their data and their end becomes
``switch_time`` + the new duration, so the figures measure the whole spliced move (the
transient over both parts, the residual window after the new end); the move ends at the
new trajectory's last position.  ``replace`` returns a ``ReplacedMove`` for the execution
it cut (the node publishes its "replaced" summary at once); the replacing execution's
``FinishedMove`` lists what it replaced (``replaced``) and its figures start where the
spliced move started.  ``execute_spliced`` is the same offline.

A plant of several inputs (``plant.n_inputs`` > 1, the hoist) executes trajectories of
``plant.joint_names`` (2-D samples, one column per joint): each joint's reference is
rebuilt as above (``rebuild.JointsReference``) and the fixed-step plant follows them all;
its positions (``position``, ``next_start``, ``end_position``) are arrays, one per joint.
The first point's rest, the end at rest and the agreement are checked per joint, the
``limits`` on the first joint and ``limits.joints`` on the others
(``checks.check_joints``).  A replacement of such a move is refused (NOT_JOINING): a
re-plan of several inputs is not planned yet.
"""
from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, clip
from ..models.base import Plant
from ..measures.sway import EDGE, SwayAccumulator
from .stepper import FixedStepPlant, blocks
from ..trajectory.checks import (Limits, check_consistency, check_count, check_end_at_rest,
                                 check_joints, check_limits)
from ..trajectory.rebuild import JointsReference, SampledReference
from ..trajectory.refusals import (INVALID, LATE, NOT_JOINING, QUEUE_FULL, START_MISMATCH,
                                   Refusal)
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
    offset: float = float("nan")  # simulation time of ``reference``'s time 0 (a switch)
    replaced: list = field(default_factory=list)  # ReplacedMove, the executions it cut

    @property
    def end(self) -> float:
        """Simulation time the move's trajectory ends (its residual window starts)."""
        return self.offset + self.reference.end


@dataclass
class ReplacedMove:
    """An execution cut at ``switch_time`` by a replacement (``PlantSimulator.replace``)."""

    plan_id: str
    tag: object  # the cut execution's (``submit``'s or ``replace``'s)
    start: float  # simulation time its trajectory started
    switch_time: float  # where it was cut: it ran for switch_time - start
    by_plan_id: str  # the replacing trajectory's
    by_tag: object


@dataclass
class FinishedMove:
    """A move's figures for every sway measure of the plant."""

    plan_id: str
    figures: dict  # sway name -> MoveFigures
    end_state: np.ndarray | None = None  # the plant's state when the residual window ended
    tag: object = None  # ``submit``'s (or the last ``replace``'s)
    replaced: tuple = ()  # ReplacedMove: the executions this spliced move cut, in order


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
        self.joints = int(plant.n_inputs)  # one trajectory joint per input
        self._rest = np.zeros(4 * self.joints)  # the references' cubics at rest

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
    def position(self):
        """The actuated position (several joints: an array, one per joint)."""
        if self.joints > 1:
            return np.array([self.x[i] for i, _, _ in self.plant.actuated])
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
        """The reference rebuilt from ``samples``; a Refusal unless they can be executed
        from where the plant will be: at most ``limits.max_points``, finite values,
        times from 0 (INVALID), the first point within ``start_tolerance`` of the plant's
        position at rest (|p0 - next_start| and |w0|: a drive asked to start elsewhere
        would jump; START_MISMATCH), the last at rest (|w_N| within ``start_tolerance``,
        |a_N| within ``limits.end_tolerance``; NOT_AT_REST) and points that agree with
        each other (``checks.check_consistency``; INCONSISTENT) unless not ``strict``,
        and, with ``limits``, the points and the reference between them within them
        (LIMIT)."""
        self._check_form(samples)
        tol = self.start_tolerance
        if self.joints > 1:
            self._check_joints_start(samples)
        elif samples.positions is not None:
            start = self.next_start
            if abs(samples.positions[0] - start) > tol:
                raise Refusal(START_MISMATCH, f"starts at {samples.positions[0]:g}, the "
                                              f"plant will be at {start:g} (more than "
                                              f"{tol:g} apart): a drive would jump")
        if self.joints == 1 and samples.velocities is not None and \
                abs(samples.velocities[0]) > tol:
            raise Refusal(START_MISMATCH, f"starts with velocity "
                                          f"{samples.velocities[0]:g}, the plant is at "
                                          f"rest (tolerance {tol:g})")
        return self._check_rest(samples)

    def _check_joints_start(self, samples: TrajectorySamples):
        """START_MISMATCH unless each joint's first point is at rest where it will be."""
        tol, start = self.start_tolerance, self.next_start
        p0 = np.asarray(samples.positions, float)[0]
        w0 = np.asarray(samples.velocities, float)[0]
        for k, name in enumerate(self.plant.joint_names):
            if abs(p0[k] - start[k]) > tol:
                raise Refusal(START_MISMATCH, f"joint {name}: starts at {p0[k]:g}, the "
                                              f"plant will be at {start[k]:g} (more than "
                                              f"{tol:g} apart): a drive would jump")
            if abs(w0[k]) > tol:
                raise Refusal(START_MISMATCH, f"joint {name}: starts with velocity "
                                              f"{w0[k]:g}, the plant is at rest "
                                              f"(tolerance {tol:g})")

    def _check_form(self, samples: TrajectorySamples):
        """INVALID: too many points, missing values, non-finite values, times not strictly
        increasing from 0."""
        limits = self.limits
        if limits is not None:
            check_count(len(samples.t), limits.max_points)
        if self.use_effort and samples.effort is None:
            raise Refusal(INVALID, f"{self.plant.name} is torque-driven: every point needs "
                                   f"an effort")
        if not self.use_effort and samples.accelerations is None or self.joints > 1 and (
                samples.positions is None or samples.velocities is None):
            raise Refusal(INVALID, "every point needs position, velocity and acceleration")
        if samples.joints != self.joints:
            raise Refusal(INVALID, f"has {samples.joints} joint(s), the {self.plant.name} "
                                   f"{self.joints}")
        for name in ("t", "positions", "velocities", "accelerations", "effort"):
            values = getattr(samples, name)
            if values is None:
                continue
            arr = np.asarray(values, float)
            bad = np.flatnonzero(~np.all(np.isfinite(arr.reshape(len(arr), -1)), axis=1))
            if bad.size:
                what = "time_from_start" if name == "t" else name
                raise Refusal(INVALID, f"non-finite {what} at point {bad[0]}")
        if abs(samples.t[0]) > 1e-9:
            raise Refusal(INVALID, f"must start at time_from_start 0, not {samples.t[0]}")
        if len(samples.t) > 1 and not np.all(np.diff(samples.t) > 0):
            k = int(np.flatnonzero(np.diff(samples.t) <= 0)[0]) + 1
            raise Refusal(INVALID, f"time_from_start must increase strictly (point {k} at "
                                   f"{samples.t[k]:g} s)")

    def _check_rest(self, samples: TrajectorySamples) -> SampledReference:
        """The end at rest, the points' agreement (when ``strict``) and the limits; the
        reference."""
        limits = self.limits
        if self.joints > 1:
            reference = JointsReference(samples)
            p = self.plant
            check_joints(samples, p.joint_names, self.start_tolerance, limits, reference, (
                p.position_unit, f"{p.position_unit}/s", f"{p.position_unit}/s^2",
                p.input_unit), self.strict)
            return reference
        if self.strict:
            check_end_at_rest(samples, self.start_tolerance,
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
        """Queue a trajectory; returns "started" or "queued (n ahead)".  A Refusal when the
        points cannot be executed (``check``) or the queue is full (QUEUE_FULL).  ``tag`` (anything)
        comes back in the move's FinishedMove."""
        reference = self.check(samples)
        if len(self.queue) >= self.queue_size:
            raise Refusal(QUEUE_FULL, f"queue full ({self.queue_size} waiting)")
        move = Move(reference, plan_id, self._last_position(samples), tag)
        ahead = len(self.queue) + (self.active is not None)
        self.queue.append(move)
        if self.active is None:
            self._start_next()
            return "started"
        return f"queued ({ahead} ahead)"

    def _last_position(self, samples: TrajectorySamples):
        """Where ``samples`` end (several joints: an array; none: ``next_start``)."""
        if samples.positions is None:
            return self.next_start
        if self.joints > 1:
            return np.array(samples.positions[-1], float)
        return float(samples.positions[-1])

    def running_since(self, plan_id: str) -> float | None:
        """The simulation time the running move began executing plan ``plan_id``'s
        trajectory (its start, or the switch that spliced it in); None when the running
        move is not that plan's."""
        move = self.active
        return move.offset if move is not None and move.plan_id == plan_id else None

    def replace(self, samples: TrajectorySamples, switch_time: float, plan_id: str = "",
                tag=None, replaces: str | None = None) -> ReplacedMove:
        """Splice ``samples`` into the running move at simulation time ``switch_time``
        (module docstring): the running trajectory up to it, then ``samples`` (their time
        counted from the switch).  Returns the cut execution; a Refusal (NOT_JOINING,
        LATE, or a check of the points) leaves the running move as it was."""
        move = self._joinable(float(switch_time), replaces)
        s = float(switch_time)
        if self.joints > 1:
            raise Refusal(NOT_JOINING, f"the {self.plant.name} has {self.joints} joints: "
                                       f"replacing its running move is not served (a "
                                       f"re-plan of several inputs is not planned yet)")
        self._check_form(samples)
        if samples.positions is None or samples.velocities is None:
            raise Refusal(INVALID, "a replacement needs positions and velocities, to join "
                                   "the running move")
        reference = self._check_rest(samples)
        if not move.reference.has_state:
            raise Refusal(NOT_JOINING, f"the running move ({_name(move)}) has no positions "
                                       f"and velocities to join")
        p_ref, w_ref, _ = move.reference.state(s - move.offset)
        p0, w0 = float(samples.positions[0]), float(samples.velocities[0])
        tol = self.start_tolerance
        if abs(p0 - p_ref) > tol or abs(w0 - w_ref) > tol:
            raise Refusal(NOT_JOINING, f"starts at position {p0:.6g}, velocity {w0:.6g}; "
                                       f"the running move's reference at the switch "
                                       f"({s:.6g} s) is at {p_ref:.6g}, {w_ref:.6g} "
                                       f"(tolerance {tol:g}): a drive would jump")
        cut = self._pieces_until(move, s)
        count, new = segments(reference, s, self.step_length)
        move.segments = itertools.chain(cut, new)
        move.remaining = len(cut) + count
        record = ReplacedMove(move.plan_id, move.tag, move.offset, s, plan_id, tag)
        move.replaced.append(record)
        move.reference, move.plan_id, move.tag, move.offset = reference, plan_id, tag, s
        move.end_position = float(samples.positions[-1])
        for monitor in move.monitors.values():
            monitor.extend(move.end - monitor.start)
        return record

    def _joinable(self, s: float, replaces: str | None) -> Move:
        """The running move, if a replacement switching at ``s`` can join it."""
        move = self.active
        if move is None:
            raise Refusal(NOT_JOINING, "no move is running to replace")
        if replaces is not None and move.plan_id != replaces:
            wanted = f"plan {clip(replaces)}" if replaces else "a move without plan id"
            raise Refusal(NOT_JOINING, f"replaces {wanted}, but the running move is "
                                       f"{_name(move)}")
        if self.queue:
            raise Refusal(NOT_JOINING, f"{len(self.queue)} move(s) are queued behind the "
                                       f"running move ({_name(move)}): a replacement "
                                       f"would run into them")
        if not s > self.t:
            raise Refusal(LATE, f"switch time {s:.6g} s has passed: the plant is at "
                                f"{self.t:.6g} s")
        if s > move.end - EDGE:
            raise Refusal(NOT_JOINING, f"switch time {s:.6g} s is not inside the running "
                                       f"move ({_name(move)}, ending at {move.end:.6g} s): "
                                       f"send it as a new move")
        if s <= move.offset:
            raise Refusal(NOT_JOINING, f"switch time {s:.6g} s is before the running move's "
                                       f"accepted switch to {_name(move)} at "
                                       f"{move.offset:.6g} s")
        return move

    def _pieces_until(self, move: Move, s: float) -> list:
        """The running move's pieces from now to ``s``, the one containing ``s`` cut to end
        there; the rest of its iterator dropped."""
        pieces, before = [], self.t
        while move.remaining:
            c, h, s0, t_after = next(move.segments)
            move.remaining -= 1
            if t_after < s - 1e-9:
                pieces.append((c, h, s0, t_after))
                before = t_after
                continue
            if t_after <= s + 1e-9:
                pieces.append((c, h, s0, s))
            else:
                pieces.append((c, s - before, s0, s))
            break
        return pieces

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
        move.start = move.offset = self.t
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
            self.x = self.stepper.advance(self.x, self._rest, self.step_length)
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
                            self.x.copy(), move.tag, tuple(move.replaced))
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


def _name(move: Move) -> str:
    return f"plan {clip(move.plan_id)}" if move.plan_id else "a move without plan id"


def execute(plant: Plant, pvals, samples: TrajectorySamples, window: float,
            start=None) -> FinishedMove:
    """The figures of every sway measure (``figures``: name -> MoveFigures) and the end
    state when a plant with parameters ``pvals``, at rest at ``start`` (default: the
    first point's position), executes ``samples`` and is watched for ``window`` s after
    the move: exactly what the plant node measures.  The points are not checked for an
    end at rest or agreement (``strict``): the verification gate judges where the
    re-simulated move ends, with its figures."""
    sim = PlantSimulator(plant, pvals, window, initial_position=_start_of(samples, start),
                         strict=False)
    sim.submit(samples)
    return sim.finish_move()


def execute_spliced(plant: Plant, pvals, first_samples: TrajectorySamples,
                    switch_after: float, second_samples: TrajectorySamples, window: float,
                    start=None) -> FinishedMove:
    """What the plant node measures when ``first_samples`` (from rest at ``start``,
    default its first position) are replaced ``switch_after`` s after their start by
    ``second_samples`` (``PlantSimulator.replace``): the figures of the whole spliced
    move (from the first move's start to ``window`` s after the second's end) and the end
    state.  As ``execute``, the points are not checked for an end at rest or agreement;
    the replacement must join the first trajectory (a Refusal otherwise)."""
    sim = PlantSimulator(plant, pvals, window, initial_position=_start_of(first_samples, start),
                         strict=False)
    sim.submit(first_samples, "first")
    sim.replace(second_samples, sim.t + float(switch_after), "second")
    return sim.finish_move()


def _start_of(samples: TrajectorySamples, start):
    """Where a plant executing ``samples`` rests at first: ``start``, else the first
    point's position (several joints: the first row), else 0."""
    if start is not None:
        return start
    return 0.0 if samples.positions is None else samples.positions[0]
