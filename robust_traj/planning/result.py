"""The planner's result: the time grid, reference, states, sensitivities, costates and
the figures of the solve; ``at_time(t)`` and ``reference(t)`` evaluate it anywhere."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from scipy.interpolate import PPoly

from ..errors import PlanningError
from ..bvp.hermite import hermite_on_grid, hermite_ppoly
from ..status import NOT_CONVERGED, SUCCESS

# Reference v(t): a quartic per mesh interval through v at theta = 0, 1/4, 1/2, 3/4, 1.
QUARTIC_NODES = np.linspace(0.0, 1.0, 5)
_VINV = np.linalg.inv(np.vander(QUARTIC_NODES, 5, increasing=True))


def time_limit_message(limit, what: str) -> str:
    """The message of a solve that ran out of its wall-clock limit of ``limit`` s."""
    return (f"time limit of {limit:g} s reached: unknown whether a plan exists ({what}); "
            f"allow more time")


def sample_times(duration: float, dt: float) -> np.ndarray:
    """Times every ``dt`` (rounded to divide the duration) from 0 to ``duration``."""
    n = max(1, int(round(duration / dt)))
    return np.linspace(0.0, duration, n + 1)


@dataclass(frozen=True)
class PlanDiagnostics:
    """What the planner found out about a request, beside the plan (``PlanResult.options``
    holds what was asked).  None: does not apply to this plan.

    - ``redundant``: robust parameters dropped, their end conditions implied to first
      order by those before them; ``robust_planned`` the ones planned with;
      ``end_conditions`` each one's number of independent end conditions;
    - ``notes``: remarks added to the message (a dropped parameter, a bound that does
      not bind);
    - ``u_max_needed``: the smallest bound on |v| the linearised move allows (None with
      ``bound_check=False``); ``unbounded_first``: the unbounded plan was tried first;
      ``bound_active``: the plan is the bounded one (False: the unbounded plan stays
      within the bound);
    - ``peak_speed``: the plan's peak |x'| (measured under a speed bound);
      ``speed_bound_active``: the plan is solved with the speed barrier;
    - ``range_worst_residual``, ``range_samples``, ``range_rounds``: a range plan's worst
      residual on its grid, plants in its QP and rounds."""

    redundant: tuple = ()
    robust_planned: tuple = ()
    end_conditions: dict = field(default_factory=dict)
    notes: tuple = ()
    u_max_needed: float | None = None
    unbounded_first: bool | None = None
    bound_active: bool | None = None
    peak_speed: float | None = None
    speed_bound_active: bool | None = None
    range_worst_residual: float | None = None
    range_samples: int | None = None
    range_rounds: int | None = None

    def summary(self) -> dict:
        """The fields in JSON-friendly form."""
        out = asdict(self)
        out.update(redundant=list(self.redundant), robust_planned=list(self.robust_planned),
                   notes=list(self.notes))
        return out


@dataclass
class PlanResult:
    """A plan.  When ``success`` is False every array is None and evaluating it raises.

    Besides the figures of the solve, what other modules use:

    - ``v_poly``: the reference v(t) on [0, duration], a ``scipy.interpolate.PPoly``
      (a quartic per mesh interval); ``v_poly.antiderivative(k)`` gives its integrals;
    - ``state_spline``: the plant's states x(t), a C^2 quintic Hermite ``PPoly``;
    - ``solution``: ``(s, Y)``, the normalised mesh and the augmented solution there
      (states, sensitivities, costates), the warm start of a later plan;
    - ``key``: the problem structure the plan was solved with (``Planner.problem``);
    - ``require()``: raises ``PlanningError`` when the plan failed;
    - ``status`` (``robust_traj.status``): SUCCESS, NOT_CONVERGED (the solve failed
      within its work limits), TIME_LIMIT (it ran out of its wall-clock limit: unknown
      whether a plan exists) or INFEASIBLE (proven: e.g. IPOPT's infeasibility); by
      default from ``success``;
    - ``options``: the request's settings (beta, gamma, u_max, tol, ...);
      ``diagnostics``: what the planner found (``PlanDiagnostics``).
    """

    success: bool
    message: str
    plant_name: str
    parameters: dict
    robust: tuple
    options: dict
    start: float
    goal: float
    duration: float
    t: np.ndarray | None = None
    v: np.ndarray | None = None
    states: np.ndarray | None = None
    sensitivities: dict = field(default_factory=dict)
    costates: np.ndarray | None = None
    cost: float = math.nan
    effort: float = math.nan
    solve_time_s: float = math.nan
    mesh_nodes: int = 0
    newton_iterations: int = 0
    refinements: int = 0
    max_error: float = math.nan
    continuation: list = field(default_factory=list)
    state_names: tuple = ()
    input_unit: str = ""
    status: str = ""
    # the states x(t): built on first use from (t, x, x', x'') at the nodes
    state_nodes: tuple | None = field(default=None, repr=False)
    _state_spline: PPoly | None = field(default=None, repr=False)
    v_poly: PPoly | None = field(default=None, repr=False)  # the reference v(t)
    solution: object = field(default=None, repr=False)  # (s, Y) for warm starts
    key: tuple = field(default=(), repr=False)  # the problem structure
    diagnostics: PlanDiagnostics = field(default_factory=PlanDiagnostics)
    # a re-plan's start (``start_state.StartState``; None: at rest at ``start``)
    start_state: object = field(default=None, repr=False)
    # the augmented states [x; S] at the nodes: (t, X, X', X''), X'' None for a cubic
    # interpolant; and the rows of x each planned parameter's block of S holds
    augmented_nodes: tuple | None = field(default=None, repr=False)
    sensitivity_rows: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if not self.status:
            self.status = SUCCESS if self.success else NOT_CONVERGED

    def record(self, **found):
        """Replace ``diagnostics`` by a copy with the fields ``found`` set."""
        self.diagnostics = replace(self.diagnostics, **found)

    @property
    def state_spline(self) -> PPoly | None:
        """The plant's states x(t), the quintic Hermite interpolant of ``state_nodes``
        (built when first asked for: the service's path does not use it)."""
        if self._state_spline is None and self.state_nodes is not None:
            self._state_spline = hermite_ppoly(*self.state_nodes)
        return self._state_spline

    @state_spline.setter
    def state_spline(self, spline):
        self._state_spline, self.state_nodes = spline, None

    def require(self):
        if not self.success:
            raise PlanningError(f"no plan: {self.message}")

    def at_time(self, t):
        """Reference and plant state at time(s) ``t`` (clipped to [0, duration])."""
        self.require()
        tt = np.clip(np.asarray(t, float), 0.0, self.duration)
        return {"v": self.v_poly(tt), "x": self.state_spline(tt)}

    def augmented_at(self, t: float):
        """(t, [x; S]) at time ``t`` (clipped to [0, duration]): the Hermite interpolant of
        the augmented solution, states and carried sensitivities alike."""
        self.require()
        from ..bvp.hermite import hermite_at

        tn, X, D1, D2 = self.augmented_nodes
        t = float(min(max(t, 0.0), self.duration))
        cell = int(min(max(np.searchsorted(tn, t, side="right") - 1, 0), len(tn) - 2))
        theta = (t - tn[cell]) / (tn[cell + 1] - tn[cell])
        out = hermite_at(tn, X, D1, D2, np.array([cell]), np.array([theta]))
        return t, np.asarray(out).reshape(-1)

    @property
    def switch_time(self):
        """s after the running plan's start at which this re-plan takes over (None: a
        plan from rest or from a measured state)."""
        return None if self.start_state is None else self.start_state.switch_time

    def reference(self, t):
        """The reference v(t): the plan inside [0, duration], zero outside."""
        self.require()
        tt = np.asarray(t, float)
        out = self.v_poly(np.clip(tt, 0.0, self.duration))
        outside = (tt < 0) | (tt > self.duration)
        if out.ndim > tt.ndim:  # several inputs: one column each
            outside = outside[..., None]
        return np.where(outside, 0.0, out)

    @property
    def v_max(self):
        """max |v| at the nodes: a number, or one per input (a list) for several."""
        self.require()
        if np.ndim(self.v) == 2:
            return np.max(np.abs(self.v), axis=0).tolist()
        return float(np.max(np.abs(self.v)))

    def sample(self, dt: float):
        """Samples every ``dt`` from 0 to the duration (the last one at the duration)."""
        self.require()
        t = sample_times(self.duration, dt)
        return t, self.at_time(t)

    def summary(self) -> dict:
        return {
            "success": self.success, "status": self.status, "message": self.message,
            "plant": self.plant_name,
            "robust": list(self.robust), "duration_s": self.duration,
            "start": _plain(self.start), "goal": _plain(self.goal), "cost": self.cost,
            "effort": self.effort, "solve_time_s": self.solve_time_s,
            "mesh_nodes": self.mesh_nodes, "newton_iterations": self.newton_iterations,
            "refinements": self.refinements, "max_error": self.max_error,
            "v_max": self.v_max if self.success else math.nan,
            "input_unit": self.input_unit, **self.options, **self.diagnostics.summary(),
            "switch_time_s": self.switch_time,
            "start_state": None if self.start_state is None else self.start_state.as_dict(),
        }


def _plain(value):
    """A position for JSON: a float, or a list of one per actuated coordinate."""
    return value.tolist() if isinstance(value, np.ndarray) else value


def build_v_poly(t_nodes, v_samples):
    """PPoly from v at the 5 quartic nodes of every interval (shape (N, 5); (N, 5, k)
    for k inputs: a vector-valued PPoly, v(t) of shape (..., k))."""
    if v_samples.ndim == 3:
        a = np.einsum("nqk,pq->npk", v_samples, _VINV)
        h = np.diff(t_nodes)
        c = a / h[:, None, None] ** np.arange(5)[None, :, None]
        return PPoly(c[:, ::-1, :].transpose(1, 0, 2).copy(), t_nodes)
    a = v_samples @ _VINV.T  # coefficients in theta, increasing powers
    h = np.diff(t_nodes)
    powers = np.arange(5)
    c = a / h[:, None] ** powers[None, :]
    return PPoly(c[:, ::-1].T.copy(), t_nodes)


def fill_from_solution(result, prob, plant, sol, P, tf):
    """``result`` (a PlanResult of ``Planner.plan``) filled from the solver's solution
    ``sol`` of problem ``prob`` (``planner.Problem``): v, cost and effort from the
    pointwise functions at the nodes and at theta = 1/4, 1/2, 3/4 of every interval on
    the solver's interpolant (quintic Hermite for MIRK6, cubic for Hermite-Simpson,
    whose value at 1/2 is the Hermite-Simpson midpoint stage).  Quadrature: Boole's rule
    on the five points (MIRK6's weights, h/90 (7, 32, 12, 32, 7)) or Simpson's rule on
    the nodes and the midpoint (Hermite-Simpson's).  The reference is the quartic per
    interval through v at the five points; the states are the interpolant itself."""
    ocp = prob.ocp
    s, Y, F, G = sol.s, sol.Y, sol.F, sol.G
    quintic = prob.solver.quintic
    t = s * tf
    N = len(s) - 1
    Yq = hermite_on_grid(s, Y, F, G if quintic else None,
                         QUARTIC_NODES[1:4])  # theta = 1/4 (N rows), 1/2, 3/4
    allp = prob.pointwise(np.concatenate([Y, Yq]), P)
    k = ocp.n_inputs  # columns: v (k of them), L, effort, u (k)
    pts = allp[:N + 1]
    q1, q2, q3 = allp[N + 1:2 * N + 1], allp[2 * N + 1:3 * N + 1], allp[3 * N + 1:]
    if k > 1:
        return _fill(result, ocp, plant, sol, tf, t, pts, q1, q2, q3, quintic)
    v = pts[:, 0]
    dt = np.diff(t)
    if quintic:
        w = np.array([7.0, 32.0, 12.0, 32.0, 7.0]) / 90
    else:
        w = np.array([1.0, 0.0, 4.0, 0.0, 1.0]) / 6
    cost, effort = (float(np.sum(dt * (w[0] * pts[:-1, k] + w[1] * q1[:, k]
                                       + w[2] * q2[:, k] + w[3] * q3[:, k]
                                       + w[4] * pts[1:, k]))) for k in (1, 2))
    samples = np.column_stack([v[:-1], q1[:, 0], q2[:, 0], q3[:, 0], v[1:]])
    return _store(result, ocp, plant, sol, tf, t, v, cost, effort, samples, quintic)


def _fill(result, ocp, plant, sol, tf, t, pts, q1, q2, q3, quintic):
    """``fill_from_solution`` of a plant with k > 1 inputs: the pointwise columns are
    v_1..v_k, L, effort, u_1..u_k; v(t) is a vector-valued quartic per interval."""
    k = ocp.n_inputs
    dt = np.diff(t)
    w = np.array([7.0, 32.0, 12.0, 32.0, 7.0]) / 90 if quintic else \
        np.array([1.0, 0.0, 4.0, 0.0, 1.0]) / 6
    cost, effort = (float(np.sum(dt * (w[0] * pts[:-1, c] + w[1] * q1[:, c]
                                       + w[2] * q2[:, c] + w[3] * q3[:, c]
                                       + w[4] * pts[1:, c]))) for c in (k, k + 1))
    v = pts[:, :k]
    samples = np.stack([v[:-1], q1[:, :k], q2[:, :k], q3[:, :k], v[1:]], axis=1)
    return _store(result, ocp, plant, sol, tf, t, v, cost, effort, samples, quintic)


def _store(result, ocp, plant, sol, tf, t, v, cost, effort, samples, quintic):
    """``result`` filled with the solution's figures (``fill_from_solution``)."""
    s, Y, F, G = sol.s, sol.Y, sol.F, sol.G
    n = plant.n_states
    result.success, result.status = True, SUCCESS
    result.message = "converged" if len(result.continuation) == 1 else \
        f"converged after {len(result.continuation) - 1} continuation steps"
    result.t, result.v = t, v
    result.states = Y[:, :n].copy()
    result.costates = Y[:, ocp.nX:].copy()
    result.sensitivities = {name: ocp.aug.full_sensitivity(Y[:, :ocp.aug.n], name)
                            for name in ocp.robust}
    result.cost, result.effort = cost, effort
    result.mesh_nodes = len(s)
    result.state_nodes = (t, Y[:, :n], F[:, :n] / tf, G[:, :n] / tf**2 if quintic else None)
    na = ocp.aug.n
    result.augmented_nodes = (t, Y[:, :na].copy(), F[:, :na] / tf,
                              G[:, :na] / tf**2 if quintic else None)
    result.sensitivity_rows = {name: list(ocp.aug.rows[name]) for name in ocp.robust}
    result.v_poly = build_v_poly(t, samples)
    result.solution = (s, Y)
    return result
