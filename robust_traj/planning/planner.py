"""The planner: builds each problem structure once, solves it with the collocation
solver, with warm starts and continuation in beta and nu when a direct solve fails.

Limits (docs/method.md, section 8): ``max_iter`` Newton iterations per mesh (30),
``max_refinements`` mesh refinements (12), ``max_nodes`` mesh nodes (20000) and a
wall-clock ``time_limit`` (60 s; None: none) over the whole solve, continuation included
(not the one-off build and compilation of a new problem structure).  A solve that fails
after its deadline passed has ``status`` TIME_LIMIT ("unknown whether a plan exists"),
and no branch takes another path because time ran short.
"""
from __future__ import annotations

import copy
import hashlib
import math
import threading
import time

import numpy as np

from ..errors import InfeasibleError, InputError, check_number as _finite
from ..models.base import SYMBOLIC, Plant
from .pmp import COST_FORMS, OptimalControlProblem
from ..status import NOT_CONVERGED, TIME_LIMIT
from .result import PlanDiagnostics, PlanResult, fill_from_solution, time_limit_message
from .end_conditions import RobustEnds, robust_end_conditions
from .plan_job import PlanJob
from ..bvp.collocation import DEFAULT_SCHEME
from ..bvp.solver import CollocationSolver
from ..bvp.built import SolverFunctions
from . import inputs, robust_continuation, speed_bound
from .guesses import default_guess, moving_guess, poly5  # noqa: F401 (planner.poly5)

# A bounded beta = 0 request is solved unbounded first (kept if its peak stays inside the
# bound) unless the linearised move of least energy peaks above BINDS_MARGIN times the
# bound (``RobustEnds.min_energy_peak``): the nonlinear unbounded plans of the scenarios
# peak within 0.4-7 % of it (test_robust_sets.py), so such a bound surely binds.  A
# wrong guess would cost only the label: a bound that does not bind leaves the bounded
# optimum at the unbounded one, blurred by the saturation's nu.
BINDS_MARGIN = 1.25


def _key(position):
    """A position as a hashable key: a float, or a tuple of one per coordinate."""
    if np.ndim(position) == 0:
        return float(position)
    return tuple(float(x) for x in position)


class Problem:
    """One problem structure: the optimal control problem and its compiled solver
    (``built.SolverFunctions``: loaded from the cache without rebuilding, or built and,
    with ``background``, answered interpreted until the library is compiled)."""

    def __init__(self, plant: Plant, robust, bounded, smooth, cost_form, sway, compile,
                 scheme=DEFAULT_SCHEME, background=False, velocity_bounded=False):
        t0 = time.perf_counter()
        with SYMBOLIC:  # CasADi's graphs (the plant's, shared) are not thread-safe
            self.ocp = OptimalControlProblem(plant, robust, bounded, smooth, cost_form, sway,
                                             velocity_bounded)
        digest = hashlib.sha256(repr(self.ocp.key).encode()).hexdigest()[:10]
        name = f"rt_{plant.name}_{digest}"
        self.functions = SolverFunctions(self.ocp, name, compile, scheme, background)
        self.build_time_s = time.perf_counter() - t0

    @property
    def solver(self) -> CollocationSolver:
        """The compiled solver, or the interpreted one while it compiles."""
        return self.functions.current

    def wait_compiled(self, timeout=None) -> bool:
        """Wait until the background compile (if any) ended; True if it did."""
        return self.functions.compiled.wait(timeout)

    def pointwise(self, Y, P):
        """Columns vref, L, effort, u at every row of Y (compiled with the solver); with
        k inputs vref and u have k columns each."""
        return self.solver.evaluate("pointwise", Y, P, 2 + 2 * self.ocp.n_inputs)


class Planner:
    """Plans rest-to-rest motions.  Keeps every built problem structure for reuse.
    ``scheme`` selects the collocation scheme of the solver ("mirk6", the default, or
    "hermite-simpson"; see ``collocation``)."""

    def __init__(self, compile: bool = True, scheme: str = DEFAULT_SCHEME,
                 background: bool = True):
        self.compile = compile
        self.scheme = scheme
        # a library not in the cache: answer interpreted while gcc compiles it
        self.background = background
        self._problems: dict = {}
        self._ends: dict = {}
        self._lock = threading.Lock()  # the dictionaries (never held during a build)
        self._building: dict = {}  # per-structure locks

    def problem(self, plant, robust=(), bounded=False, smooth=False, cost_form="squared",
                sway=None, velocity_bounded=False) -> Problem:
        """The built problem of this structure, built on first use.  One lock per
        structure: building (or compiling) one never blocks requests for the others."""
        key = (plant.structure, tuple(robust), bool(bounded), bool(smooth), cost_form,
               sway or plant.cost_sway, bool(velocity_bounded))
        prob = self._problems.get(key)
        if prob is not None:
            return prob
        with self._lock:
            lock = self._building.setdefault(key, threading.Lock())
        with lock:
            prob = self._problems.get(key)
            if prob is None:
                prob = Problem(plant, robust, bounded, smooth, cost_form, sway,
                               self.compile, self.scheme, self.background,
                               velocity_bounded)
                with self._lock:
                    self._problems[key] = prob
        return prob

    # ------------------------------------------------------------------ plan
    def plan(self, plant: Plant, params=None, *, start=0.0, goal=1.0, duration=1.0,
             robust=(), beta=0.0, gamma=500.0, u_max=None, smooth=False, smooth_time=None,
             cost_form="squared", sway=None, nu=1e-9, tol=1e-6, max_nodes=20000,
             max_iter=30, max_refinements=12, time_limit=60.0, warm_start=None,
             n_mid=None, bound_check=True, continuation=True, speed_max=None,
             speed_barrier=None, start_state=None, input_weights=None) -> PlanResult:
        """Plan the move ``start -> goal`` of the actuated coordinate in ``duration`` s.

        Minimises ``int_0^tf 1/2 v^2 + beta exp(gamma s^2) dt`` (``s`` the sway; the
        paper's printed ``beta exp((gamma s)^2)`` with ``cost_form="paper"``) subject to
        the plant's dynamics with the lag ``a' = (v - a) / tau``, rest at both ends and,
        for a robust plan, ``S = dx/dmu = 0`` at both ends for each ``mu`` in ``robust``.

        Parameters
        ----------
        plant : Plant
            The model (``robust_traj.models``).
        params : dict, optional
            Parameter values by name (the model's defaults for the rest), in the model's
            units (m, kg, s, N m/rad, ...).
        start, goal : float or sequence of float
            Actuated coordinate at t = 0 and t = tf, in m (cart) or rad (motor); one
            value per actuated coordinate for a plant with several inputs
            (``plant.n_inputs``; the hoist: cart position and cable length).
        start_state : start_state.StartState, optional
            A re-plan: the move starts from this state (where a running plan is at its
            switch time, its sensitivities carried; or a measured state, S = 0) instead of
            at rest at ``start`` (then ignored: the state's position), and ends at rest at
            ``goal`` with S(tf) = 0, so that a running plan's executed part and this one
            are one robust move.  Refused (InfeasibleError) when the start already
            violates ``u_max`` (the drive's acceleration, a smooth plan's reference) or
            ``speed_max``.
        duration : float
            The move time tf, in s.
        robust : sequence of str
            Parameters the plan is made insensitive to (empty: a nominal plan).  Those
            whose end conditions the ones before them imply to first order are dropped
            (``diagnostics.redundant``, named in ``message``; ``diagnostics.end_conditions``
            counts each one's independent conditions, ``diagnostics.robust_planned`` the
            parameters planned with): ``end_conditions.robust_end_conditions``.
        beta : float
            Weight of the transient-sway term (of the cost's unit, ``input_unit^2 s``).
        gamma : float
            Steepness of the sway term, in 1/(sway unit)^2 (the paper's 500 for metres).
        u_max : float, optional
            Bound on |v| in ``plant.input_unit`` (m/s^2 or N m), by the smooth saturation
            of the 2016 paper with ``nu``; None: unbounded.  A bound the unbounded plan
            stays within gives that plan (``diagnostics.bound_active`` False); the
            unbounded plan is not tried when the bound surely binds (``BINDS_MARGIN``;
            ``diagnostics.unbounded_first`` False).  With several inputs one bound per
            input (a number: the same for every input); each is refused below its own
            coordinate's rigid bound 4 |D_k| / tf^2 (the linearised estimates are
            single-input).
        input_weights : sequence of float, optional
            With several inputs, the effort weights w_2, ... of the inputs after the
            first: the cost's effort is 1/2 (v_1^2 + w_2 v_2^2 + ...) (default 1 each).
        speed_max, speed_barrier : float, optional
            Bound on the actuated speed |x'| (``plant.position_unit``/s; None: none) and
            its barrier's relative weight (``speed_bound``, the method and its checks);
            ``diagnostics.peak_speed`` and ``diagnostics.speed_bound_active``.
        smooth : bool
            The reference becomes a state driven by its rate, so it starts and ends at
            zero; the rate is weighted by ``smooth_time^2`` (s; default 2 % of tf).
        cost_form : {"squared", "paper"}
            The sway term's form (docs/method.md, section 2).
        sway : str, optional
            The sway measure in the cost (``plant.sways``; default ``plant.cost_sway``).
        nu : float
            Smoothing of the saturation (dimensionless, 1e-9).
        tol : float
            Relative collocation tolerance of the mesh refinement.
        max_nodes, max_iter, max_refinements : int
            Limits of the mesh, of Newton iterations per mesh, of refinements.
        time_limit : float or None
            Wall-clock limit of the solve, in s (building a new problem structure, which
            compiles it once, does not count; None: no limit).  Running out of it gives
            ``status`` TIME_LIMIT: unknown whether a plan exists.
        warm_start : PlanResult, optional
            A plan of the same problem structure to start from.
        n_mid : int, optional
            Nodes of the initial graded mesh between its end layers.
        bound_check : bool
            With ``u_max``: refuse a bound below the estimate and try the unbounded plan
            first (see ``u_max``).  False solves the bounded problem at once, for a
            caller that has made both checks (``shortest``); ``diagnostics.u_max_needed``
            is then None.
        continuation : bool
            When the direct solve fails (beta > 0 or a bound), try again by continuation
            in beta and nu from the default guess.  False reports the failure at once.

        Returns
        -------
        PlanResult
            ``success`` False with the reason in ``message`` and no trajectory when the
            solve fails.

        Raises
        ------
        InputError
            Bad input, naming the field, before any problem is built: also a set of
            uncertain parameters no input can meet the end conditions of (``robust``) and
            a bound below the smallest peak of the linearised move (``u_max``, with the
            bound needed).
        """
        job = self._job(plant, params, start, goal, duration, robust, beta, gamma, smooth,
                        smooth_time, cost_form, sway, nu, tol, max_nodes, max_iter,
                        max_refinements, time_limit, warm_start, n_mid, bound_check,
                        continuation, speed_max, speed_barrier, u_max, start_state,
                        input_weights)
        if u_max is None:
            return self._solve(job, None)
        if inputs.count(plant) > 1:
            return self._bounded_inputs(job, inputs.bounds(plant, u_max), bound_check)
        u_max = _finite("u_max", u_max, positive=True)
        self._check_start_within(job, u_max)
        if not bound_check:
            result = self._solve(job.bounded(u_max, u_max_needed=None), u_max)
            result.record(bound_active=True)
            return result
        need = self.bound_needed(plant, job.ends, job.start, job.goal, job.tf, job.pvals,
                                 moving=job.moving)
        if u_max < need:
            what = f" robust to {', '.join(job.ends.requested)}" if job.ends.requested else ""
            route = "from the start state to rest" if job.moving else "from rest to rest"
            raise InfeasibleError(
                "u_max", f"a bound of {u_max:g} {plant.input_unit} cannot "
                f"move {abs(job.goal - job.start):g} {plant.position_unit} in "
                f"{job.tf:g} s {route}{what}: at least {need:.4g} is "
                f"needed (the smallest peak of an input that meets the move's "
                f"end conditions, on the linearised model)")
        return self._bounded(job, u_max, need)

    def _bounded_inputs(self, job: PlanJob, u_max, bound_check=True) -> PlanResult:
        """The plan of a plant with several inputs under one bound per input (``u_max``,
        an array): each refused below its coordinate's rigid bound; the unbounded plan
        when every input stays inside its bound, else the bounded one (at once without
        ``bound_check``: the shortest search's trials)."""
        plant = job.plant
        need = inputs.rigid_bounds(job.start, job.goal, job.tf)
        labels = inputs.labels(plant)
        for k, (bound, lower) in enumerate(zip(u_max, need)):
            if bound < lower:
                raise InfeasibleError(
                    "u_max", f"a bound of {bound:g} on the {labels[k]} cannot move "
                    f"{plant.state_names[plant.actuated[k][0]]} by "
                    f"{abs(job.goal[k] - job.start[k]):g} in {job.tf:g} s from rest to "
                    f"rest: at least {lower:.4g} is needed (the rigid bang-bang move)")
        bound = tuple(float(b) for b in u_max)
        job = job.bounded(bound, u_max_needed=tuple(float(x) for x in need),
                          unbounded_first=bool(bound_check))
        if not bound_check:
            result = self._solve(job, u_max)
            result.record(bound_active=True)
            return result
        free = self._solve(job, None)
        if free.status == TIME_LIMIT:
            return free
        if free.success:
            peak = inputs.peaks(free.v_poly(np.linspace(0.0, free.duration,
                                                        16 * len(free.t))))
            if np.all(peak <= u_max):
                note = ("the bounds do not bind (the unbounded plan's peaks are "
                        + ", ".join(f"{x:.4g}" for x in peak) + ")")
                free.record(bound_active=False, notes=free.diagnostics.notes + (note,))
                free.message += f"; {note}"
                return free
        result = self._solve(job, u_max)
        result.record(bound_active=True)
        return result

    @staticmethod
    def _check_start_within(job: PlanJob, u_max):
        """InfeasibleError when a re-plan's start already violates the bound ``u_max``:
        the drive's acceleration (the lag's state) or a smooth plan's reference."""
        st, plant = job.start_state, job.plant
        if st is None:
            return
        values = []
        if plant.input_index is not None:
            values.append((f"the drive's {plant.state_names[plant.input_index]}",
                           float(st.x[plant.input_index])))
        if job.smooth and st.reference is not None:
            values.append(("the reference", st.reference))
        for what, value in values:
            if abs(value) >= u_max:
                raise InfeasibleError(
                    "u_max", f"the start already violates the bound: {what} is "
                    f"{value:.6g} {plant.input_unit}, not below {u_max:g}; a bound above "
                    f"{abs(value):.6g} is needed")

    def _job(self, plant, params, start, goal, duration, robust, beta, gamma, smooth,
             smooth_time, cost_form, sway, nu, tol, max_nodes, max_iter, max_refinements,
             time_limit, warm_start, n_mid, bound_check, continuation, speed_max,
             speed_barrier, u_max, start_state=None, input_weights=None) -> PlanJob:
        """``plan``'s arguments checked (InputError naming the field) into a PlanJob,
        with the end conditions robustness asks (refused when no input can meet them;
        redundant parameters dropped): before any problem is built or solved."""
        t_start = time.perf_counter()
        pvals = plant.parameter_vector(params)
        tf = _finite("duration", duration, positive=True)
        weights = inputs.weights(plant, input_weights)
        if inputs.count(plant) > 1:
            for name, value in (("start_state", start_state), ("speed_max", speed_max),
                                ("smooth", smooth or None)):
                if value is not None:
                    raise InputError(name, f"the {plant.name} has {inputs.count(plant)} "
                                           "inputs: re-plans, smooth plans and the speed "
                                           "bound are planned for single-input plants only")
        if start_state is not None:
            if start_state.plant.name != plant.name or \
                    len(start_state.x) != plant.n_states:
                raise InputError("start_state", f"is a state of the "
                                                f"{start_state.plant.name}, not of the "
                                                f"{plant.name}")
            start = start_state.position
        start = inputs.positions(plant, "start", start)
        goal = inputs.positions(plant, "goal", goal)
        beta = _finite("beta", beta, nonnegative=True)
        gamma = _finite("gamma", gamma, nonnegative=True)
        nu = _finite("nu", nu, positive=True)
        tol = _finite("tol", tol, positive=True)
        if cost_form not in COST_FORMS:
            raise InputError("cost_form", f"must be one of {COST_FORMS}, got {cost_form!r}")
        if smooth:
            smooth_time = 0.02 * tf if smooth_time is None else \
                _finite("smooth_time", smooth_time, positive=True)
        deadline = t_start + (math.inf if time_limit is None else
                              _finite("time_limit", time_limit, positive=True))
        ends = self.end_conditions(plant, tuple(robust or ()), pvals, start, goal,
                                   start_state, tf)
        options = dict(beta=beta, gamma=gamma, u_max=None, smooth=bool(smooth),
                       smooth_time=smooth_time, cost_form=cost_form,
                       sway=sway or plant.cost_sway, nu=nu, tol=tol)
        if weights is not None:
            options["input_weights"] = tuple(float(w) for w in weights)
        diagnostics = PlanDiagnostics(redundant=ends.redundant, robust_planned=ends.planned,
                                      end_conditions=dict(ends.conditions),
                                      notes=(ends.note(),) if ends.redundant else ())
        if speed_max is not None:
            speed_max, weight = speed_bound.check_request(
                plant, pvals, start, goal, tf, speed_max, speed_barrier, u_max,
                None if start_state is None else start_state.x[plant.velocity_index])
            options.update(speed_max=speed_max, speed_barrier=weight)
        limits = dict(tol=tol, max_nodes=int(max_nodes), max_iter=int(max_iter),
                      max_refinements=int(max_refinements), deadline=deadline)
        return PlanJob(plant=plant, pvals=pvals, ends=ends, start=start, goal=goal, tf=tf,
                       beta=beta, gamma=gamma, nu=nu, eps=(smooth_time or 1.0) ** 2,
                       smooth=smooth, cost_form=cost_form, sway=sway, n_mid=n_mid,
                       warm_start=warm_start, limits=limits, options=options,
                       diagnostics=diagnostics, t_start=t_start,
                       continuation=bool(continuation), speed_max=speed_max,
                       check_speed=bound_check, time_limit=time_limit,
                       start_state=start_state)

    def _bounded(self, job: PlanJob, u_max, need) -> PlanResult:
        """The plan under the bound ``u_max`` (at least ``need``): the unbounded plan when
        its reference stays inside the bound (the saturation would only blur it), tried
        first unless the bound surely binds (``BINDS_MARGIN``); else the bounded one."""
        plant = job.plant
        surely = job.beta == 0 and not job.smooth and \
            job.ends.min_energy_peak(job.tf) > BINDS_MARGIN * u_max
        job = job.bounded(u_max, u_max_needed=need, unbounded_first=not surely)
        free = None if surely else self._solve(job, None)
        if free is not None and free.status == TIME_LIMIT:
            return free  # with more time it might have been the answer: unknown
        if free is not None and free.success:
            peak = self._peak(free)
            if peak <= u_max:
                note = (f"the bound {u_max:g} {plant.input_unit} does not bind (the "
                        f"unbounded plan's peak is {peak:.4g})")
                free.record(bound_active=False, notes=free.diagnostics.notes + (note,))
                free.message += f"; {note}"
                return free
        result = self._solve(job, u_max)
        result.record(bound_active=True)
        if result.status == NOT_CONVERGED and u_max < 1.05 * need:
            result.message += (f" (the bound {u_max:g} {plant.input_unit} is within "
                               f"{100 * (u_max / need - 1):.2g} % of the smallest peak the "
                               f"linearised move allows, {need:.4g}: the input must be "
                               f"nearly bang-bang, which the solver may not reach; allow "
                               f"a slightly larger bound or more time)")
        return result

    def end_conditions(self, plant, robust, pvals, start, goal, start_state=None,
                       tf=None) -> RobustEnds:
        """``end_conditions.robust_end_conditions`` of a request, memoised (a few ms per
        parameter; InputError when no plan can be robust to the set); a re-plan's
        (``start_state``) is not memoised."""
        if start_state is not None:
            return robust_end_conditions(plant, robust, pvals, start, goal, start_state)
        key = (plant.structure, tuple(robust), tuple(np.asarray(pvals, float).tolist()),
               _key(start), _key(goal))
        if plant.position_dependent:  # decided along the move: its duration counts
            key += (float(tf),)
        out = self._ends.get(key)
        if out is None:
            out = robust_end_conditions(plant, robust, pvals, start, goal, tf=tf)
            with self._lock:
                if len(self._ends) > 512:
                    self._ends.clear()
                self._ends[key] = out
        return out

    @staticmethod
    def bound_needed(plant, ends: RobustEnds, start, goal, tf, pvals, moving=False) -> float:
        """The smallest |v| bound a move can have: the larger of the plant's rigid-body
        bound (``min_input_bound``, of a move from rest: not for a ``moving`` start) and
        the dual lower bound of the minimum-peak input of the linearised move with all
        its end conditions (``Linearised.min_peak``, from the moving start if any)."""
        need = 0.0 if moving else plant.min_input_bound(goal - start, tf, pvals)
        lower = ends.min_peak(tf)[0]
        return max(need, lower) if math.isfinite(lower) else need

    @staticmethod
    def _peak(plan) -> float:
        """max |v(t)| of a plan, on 16 points per mesh interval."""
        t = np.linspace(0.0, plan.duration, 16 * len(plan.t))
        return float(np.max(np.abs(plan.v_poly(t))))

    def _solve(self, job: PlanJob, u_max) -> PlanResult:
        """The plan bounded by ``u_max`` (None: unbounded) and the job's ``speed_max``."""
        return speed_bound.plan_within(self._solve_once, job, u_max)

    def _solve_once(self, job: PlanJob, u_max, speed_max) -> PlanResult:
        """One solve of the planned set, bounded by ``u_max`` and ``speed_max`` (None:
        unbounded), with continuation when the direct solve fails."""
        plant, pvals, ends, tf = job.plant, job.pvals, job.ends, job.tf
        start, goal, smooth, n_mid = job.start, job.goal, job.smooth, job.n_mid
        beta, nu = job.beta, job.nu
        bounded = u_max is not None
        t_build = time.perf_counter()
        prob = self.problem(plant, ends.planned, bounded, smooth, job.cost_form, job.sway,
                            speed_max is not None)
        # building (and compiling) a new problem structure is a one-off, cached on disk:
        # it does not count against the time limit (a big robust set compiles for ~50 s)
        kw = dict(job.limits, deadline=job.limits["deadline"] + time.perf_counter() - t_build)
        ocp = prob.ocp
        # the barrier's weight: the relative one times the square of the rigid bang-bang
        # move's input, the scale of the effort's integrand
        weight = job.options.get("speed_barrier") or speed_bound.VELOCITY_BARRIER_WEIGHT
        eps_v = 0.0 if speed_max is None else \
            weight * plant.min_input_bound(goal - start, tf, pvals) ** 2
        P = ocp.runtime_vector(pvals, tf, beta, job.gamma, nu,
                               1.0 if u_max is None else u_max, job.eps,
                               speed_max or 1.0, eps_v, job.options.get("input_weights"))
        moving = self._moving(job, ocp)
        rows = ends.linear.end_rows() if plant.position_dependent and ends.planned else None
        bc = ocp.boundary_conditions(start, goal, pvals, None if moving is None else moving[0],
                                     rows)
        warm_start = job.warm_start
        warm = warm_start is not None and getattr(warm_start, "key", None) == ocp.key \
            and warm_start.solution is not None
        if warm:
            s, Y = warm_start.solution
            Y = Y.copy()
        else:
            s, Y = self.initial_guess(prob, plant, pvals, start, goal, tf, smooth, n_mid,
                                      speed_max, moving)
        steps = []

        def solve(P):  # from the guess, with continuation in beta and nu on failure
            sol = prob.solver.solve(s, Y, P, bc, coarse_start=not warm, **kw)
            steps.append(("direct" if P is P_final else f"eps_v={P[-1]:.3g}",
                          sol.success, sol.message))
            if not sol.success and (beta > 0 or bounded) and job.continuation:
                sol = self._continuation(prob, plant, pvals, start, goal, tf, smooth,
                                         n_mid, P, bc, beta, nu, bounded, kw, steps,
                                         speed_max, moving)
            if not sol.success and job.continuation and speed_max is None and \
                    time.perf_counter() <= kw["deadline"]:  # from the smaller robust set
                sol = robust_continuation.from_fewer(self, job, prob, P, bc, kw, u_max,
                                                     speed_max, steps) or sol
            return sol

        P_final = P
        if speed_max is not None:
            sol = speed_bound.solve_bounded(prob.solver, P, weight, warm and warm_start,
                                            (s, Y), solve, bc, kw, steps)
        else:
            sol = solve(P)
        solve_time = time.perf_counter() - job.t_start
        result = PlanResult(False, sol.message, plant.name, plant.parameter_dict(pvals),
                            ends.requested, dict(job.options), start, goal, tf,
                            solve_time_s=solve_time, continuation=steps,
                            state_names=plant.state_names, input_unit=plant.input_unit,
                            key=ocp.key, diagnostics=job.diagnostics,
                            start_state=job.start_state)
        result.newton_iterations = sol.newton_iterations
        result.refinements = sol.refinements
        result.max_error = sol.max_error
        if not sol.success:  # past the deadline, whatever stopped it may have been the limit
            late = time.perf_counter() > kw["deadline"]
            result.status, result.message = (TIME_LIMIT, time_limit_message(
                job.time_limit, f"the TPBVP solve stopped: {sol.message}")) if late \
                else (NOT_CONVERGED, f"the TPBVP solve failed: {sol.message}")
            return result
        failed = result
        result = fill_from_solution(copy.copy(result), prob, plant, sol, P, tf)
        if not speed_bound.within(result, failed, plant, speed_max, job.limits["tol"]):
            return failed
        result.message = "; ".join([result.message, *result.diagnostics.notes])
        return result

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _moving(job: PlanJob, ocp):
        """A re-plan's (X(0), actuated acceleration there) in the layout of ``ocp``
        (None from rest): the start state's plant state and the planned set's carried
        sensitivities, a smooth plan's reference from the state's (or the drive's)."""
        st = job.start_state
        if st is None:
            return None
        plant = job.plant
        z0 = st.reference
        if z0 is None:
            z0 = float(st.x[plant.input_index]) if plant.input_index is not None else 0.0
        return ocp.initial_state(st, z0), st.actuated_acceleration(job.pvals)

    def initial_guess(self, prob, plant, pvals, start, goal, tf, smooth, n_mid=None,
                      speed_max=None, moving=None):
        """``guesses.default_guess`` on the problem's initial mesh (``moving_guess`` from
        a re-plan's ``moving`` = (X(0), acceleration))."""
        if moving is not None:
            return moving_guess(prob.ocp, dict(prob.solver.initial_mesh), plant, pvals,
                                goal, tf, moving[0], moving[1], n_mid, speed_max)
        return default_guess(prob.ocp, dict(prob.solver.initial_mesh), plant, pvals, start,
                             goal, tf, smooth, n_mid, speed_max)

    def _continuation(self, prob, plant, pvals, start, goal, tf, smooth, n_mid, P, bc,
                      beta, nu, bounded, kw, steps, speed_max=None, moving=None):
        """Reach the target from an easy problem: beta = 0 and a soft saturation (nu =
        1e-2) first, then beta up and nu down, halving a step whenever a solve fails."""
        s, Y = self.initial_guess(prob, plant, pvals, start, goal, tf, smooth, n_mid,
                                  speed_max, moving)
        ib, inu = prob.ocp.n_plant_params + 1, prob.ocp.n_plant_params + 3
        # the path: (beta, nu) from (0, nu0) to (beta, nu), nu moving in log10
        nu0 = max(nu, 1e-2) if bounded else nu
        path = lambda lam: (beta * lam, 10 ** ((1 - lam) * math.log10(nu0) + lam * math.log10(nu)))
        # lam: the point tried; done: the last one solved (its solution is the guess);
        # a failure halves the increment from done, a success doubles it (to 1 at most)
        lam, done, step, last = 0.0, None, 1.0, None
        while True:
            Pk = P.copy()
            Pk[ib], Pk[inu] = path(lam)
            sol = prob.solver.solve(s, Y, Pk, bc, **kw)
            steps.append((f"beta={Pk[ib]:.4g}, nu={Pk[inu]:.2e}", sol.success, sol.message))
            if sol.success:
                last, done = sol, lam
                s, Y = sol.s, sol.Y
                if lam >= 1.0:
                    return sol
                lam = min(1.0, done + step)
                step = min(1.0, 2 * step)
            else:
                step = (lam - done) / 2 if done is not None else 0.0
                if last is None or time.perf_counter() > kw["deadline"] or step < 1 / 64:
                    return sol
                lam = done + step
