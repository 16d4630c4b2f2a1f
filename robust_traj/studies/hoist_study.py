"""``robust-traj compare hoist``: what users would pick instead of the robust plan to
travel and hoist, measured on the same move under the same acceleration bounds.

The move is the hoist scenario's (``config/scenarios/hoist.yaml``): the cart from 0 to
0.3 m while the cable (the hoist's encoder length l) goes from 0.8 m to 0.47 m.  Every
strategy respects the same bounds |v_cart| <= U_cart and |v_hoist| <= U_hoist on the two
acceleration references (``--u-max``; default 0.5 and 0.3 m/s^2, below the scenario's 2
m/s^2 drive limits, about the robust 3 s plan's peaks of 0.61 and 0.28).  The strategies:

(a) ``hoist, then ZVD travel``: the cable alone first, a plain poly5 rest-to-rest move in
    the shortest 10 ms multiple within U_hoist (hoisting at rest, with both angles zero,
    excites no sway: the angles' equations are forced only through sin of the angles and
    the cart's acceleration), then the cart's poly5 shaped by a ZVD tuned to the final
    length 0.47 m.
(b) ``ZVD at the mean length``: cart and cable together, both starting at 0 and ending at
    tf: the cable a plain poly5 over [0, tf], the cart's poly5 shaped by a ZVD tuned to
    the mean length (0.8 + 0.47) / 2 = 0.635 m.
(c) ``ZVD at the instantaneous length`` (the usual industrial fix): as (b), with the ZVD's
    impulse times following the period at the planned cable length l(t):
    t_k(t) = k T(l(t)) / 2, k = 0, 1, 2, amplitudes 1/4, 1/2, 1/4, applied to the cart's
    position: y(t) = sum_k A_k y0(t - t_k(t)) (``shaping.varying``; its acceleration
    with the terms of t_k' and t_k'' is the reference).  The move ends when the last
    impulse's profile does: tf = Tc + T(l_goal).
(d) ``robust plan``: the planner's plan robust to L2 (as ``robust-traj plan hoist``) with
    the same bounds as u_max per input, twice: in the same total time as (b), an
    equal-time comparison of the residual; and the shortest robust move under the bounds
    to 1 ms (``planning.shortest_move``, as ``plan hoist --shortest``: the duration 1 ms
    below refused by a plan warm-started from the found one).

Every shaper cancels the double pendulum's first (dominant) mode only, as industrial
anti-sway does; its frequency is the closed form of two point masses on two cables
(``double_pendulum_period``: m1 L1 L2 w^4 - M g (L1 + L2) w^2 + M g^2 = 0, the smaller
root, at the nominal m1, m2, L2 and L1 = l), which equals the model's linearised mode at
that length.  The shapers of (a) and (b) have their impulse times rounded to 1 ms, (c)'s
are continuous.  Each shaped move is sized as the crane's comparison sizes its shapers:
the shortest total duration on a 10 ms grid (scanned upward from max(delay, the
bang-bang bound 2 sqrt(D / U))) whose shaped cart reference, and cable reference, peak
within the bounds (peaks sampled every 0.2 ms).

Evaluation: each strategy is simulated (``simulate_compiled``: fixed DOP853 steps on the
1 ms output grid and the move's breakpoints; it agrees with solve_ivp at rtol 1e-10 to
1e-6 relative, ``test/studies/test_hoist_study.py``) on the nonlinear hoist at the
nominal parameters and with each uncertain parameter changed alone: L2, m1 and m2 at
x 0.8 and x 1.2, and the encoder offset dL (nominally 0) at -+0.2 x 0.47 m = -+0.094 m
(the physical L1 20 % off at the final length).  The sway is the load's horizontal
offset from the cart ("physical", with the perturbed plant's own lengths); transient
peak during the move, residual peak in the 3 s after its end
(``measures.sway.sway_figures``).  Rows give each strategy's total time, nominal
figures, every perturbed residual and the worst.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, PlanningError
from ..measures.sway import sway_figures
from ..models.scenarios import load_scenario
from ..shaping.profiles import PROFILES, ShapedProfile
from ..shaping.shapers import round_times, zvd
from ..shaping.varying import VaryingShapedProfile
from ..simulation.simulate import simulate_compiled
from ..simulation.verify import plan_reference

DEFAULT_U_MAX = (0.5, 0.3)
GRID = 0.01          # s, the durations' grid
PEAK_DT = 2e-4       # s, the sampling of a reference's peak
IMPULSE_PERIOD = 1e-3
WINDOW = 3.0         # s after the move
FACTORS = (0.8, 1.2)
RELATIVE = ("L2", "m1", "m2")
STRATEGIES = ("a", "b", "c", "robust", "robust-shortest")
LABELS = {"a": "(a) hoist, then ZVD travel (final length)",
          "b": "(b) together, ZVD at the mean length",
          "c": "(c) together, ZVD at the instantaneous length",
          "robust": "robust plan (L2), the time of (b)",
          "robust-shortest": "robust plan (L2), shortest"}


# --------------------------------------------------------------------------- the mode
def double_pendulum_period(L1, L2, m1, m2, g):
    """(T, dT/dL1, d^2T/dL1^2) of the first mode of point masses m1 at L1 and m2 at L2
    below it: T = 2 pi / w, w^2 the smaller root of a w^4 - b w^2 + c = 0 with
    a = m1 L1 L2, b = M g (L1 + L2), c = M g^2, i.e. w^2 = 2c / q, q = b + sqrt(b^2 - 4ac),
    T = 2 pi sqrt(q / (2c)); arrays in L1."""
    L1 = np.asarray(L1, float)
    M = m1 + m2
    a, b, c = m1 * L1 * L2, M * g * (L1 + L2), M * g * g
    da, db = m1 * L2, M * g
    disc = b * b - 4 * a * c
    ddisc, dddisc = 2 * b * db - 4 * da * c, 2 * db * db
    r = np.sqrt(disc)
    q = b + r
    dq = db + ddisc / (2 * r)
    ddq = dddisc / (2 * r) - ddisc**2 / (4 * r**3)
    K = 2 * math.pi / math.sqrt(2 * c)
    sq = np.sqrt(q)
    return K * sq, K * dq / (2 * sq), K * (ddq / (2 * sq) - dq**2 / (4 * q * sq))


# --------------------------------------------------------------------------- moves
class TwoDriveMove:
    """The two references of a move: the cart's ``cart`` starting at ``cart_start`` and
    the cable's ``hoist`` starting at ``hoist_start`` (each a ``Reference``, zero
    outside its own span); ``self(t)`` is (v_cart, v_hoist), of shape (2,) or (T, 2)."""

    def __init__(self, cart, hoist, cart_start=0.0, hoist_start=0.0):
        self.cart, self.hoist = cart, hoist
        self.cart_start, self.hoist_start = float(cart_start), float(hoist_start)
        self.duration = max(self.cart_start + cart.duration, self.hoist_start + hoist.duration)
        self.breakpoints = np.unique(np.concatenate(
            [self.cart_start + cart.breakpoints, self.hoist_start + hoist.breakpoints]))

    def accel(self, t):
        t = np.asarray(t, float)
        return np.stack([np.asarray(self.cart.accel(t - self.cart_start), float),
                         np.asarray(self.hoist.accel(t - self.hoist_start), float)], axis=-1)

    def __call__(self, t):
        if np.ndim(t) == 0:  # the integrator's scalar path (ShapedProfile's on floats)
            t = float(t)
            return np.array([float(self.cart(t - self.cart_start)),
                             float(self.hoist(t - self.hoist_start))])
        return self.accel(t)

    def cable(self, t, l0):
        return l0 + np.asarray(self.hoist.position(np.asarray(t, float) - self.hoist_start))

    def peaks(self):
        t = np.arange(0.0, self.duration + PEAK_DT / 2, PEAK_DT)
        return np.max(np.abs(self.accel(t)), axis=0)


def _poly5(distance, duration):
    return ShapedProfile("poly5", distance, duration)


def _fits(move, u_max):
    return bool(np.all(move.peaks() <= np.asarray(u_max) * (1 + 1e-12)))


def _scan(build, lower, u_max, what):
    """The first duration on the 10 ms grid from ``lower`` whose move (``build(tf)``,
    None when it cannot be built) fits ``u_max``: (tf, move)."""
    tf = GRID * math.ceil(lower / GRID - 1e-9)
    for _ in range(2000):
        move = build(tf)
        if move is not None and _fits(move, u_max):
            return round(tf, 6), move
        tf += GRID
    raise InputError("--u-max", f"{what}: no move within the bounds up to {tf:g} s")


def _zvd_times(period):
    A, T = zvd(2 * math.pi / period)
    return A, round_times(T, IMPULSE_PERIOD)


@dataclass
class Setup:
    """The move and the nominal values the strategies are designed with."""

    plant: object
    params: dict
    start: tuple
    goal: tuple
    u_max: tuple
    sc: object = None
    periods: dict = field(default_factory=dict)

    def period(self, length):
        p = self.params
        return double_pendulum_period(length + p["dL"], p["L2"], p["m1"], p["m2"], p["g"])

    @property
    def distances(self):
        return self.goal[0] - self.start[0], self.goal[1] - self.start[1]


def hoist_then_travel(s: Setup):
    """(a): the cable first (shortest poly5 within U_hoist), then the cart's ZVD-shaped
    poly5 tuned to the final length."""
    D, Dh = s.distances
    U, Uh = s.u_max
    Th = GRID * math.ceil(math.sqrt(10 / math.sqrt(3) * abs(Dh) / Uh) / GRID - 1e-9)
    hoist = _poly5(Dh, Th)
    period = float(s.period(s.goal[1])[0])
    A, T = _zvd_times(period)

    def build(tf):
        if tf <= T[-1]:
            return None
        return TwoDriveMove(ShapedProfile("poly5", D, tf, A, T), hoist, cart_start=Th)

    tf, move = _scan(build, max(T[-1], 2 * math.sqrt(abs(D) / U)), (U, math.inf),
                     "(a) the travel")
    return move, {"period_s": period, "design_length_m": s.goal[1], "hoist_time_s": Th,
                  "travel_time_s": tf}


def together_constant(s: Setup):
    """(b): cart and cable together over [0, tf]; the cart's ZVD at the mean length."""
    D, Dh = s.distances
    length = 0.5 * (s.start[1] + s.goal[1])
    period = float(s.period(length)[0])
    A, T = _zvd_times(period)

    def build(tf):
        if tf <= T[-1]:
            return None
        return TwoDriveMove(ShapedProfile("poly5", D, tf, A, T), _poly5(Dh, tf))

    tf, move = _scan(build, max(T[-1], 2 * math.sqrt(abs(D) / s.u_max[0])), s.u_max,
                     "(b)")
    return move, {"period_s": period, "design_length_m": length}


def together_varying(s: Setup):
    """(c): as (b) with the ZVD's times k T(l(t)) / 2 at the planned cable length."""
    D, Dh = s.distances
    A = np.array([0.25, 0.5, 0.25])
    c = np.array([0.0, 0.5, 1.0])
    T_end = float(s.period(s.goal[1])[0])

    def build(tf):
        if tf <= T_end:
            return None
        hoist = _poly5(Dh, tf)

        def period(t):
            t = np.clip(np.asarray(t, float), 0.0, tf)
            s_ = t / tf
            _, dl, ddl, _ = PROFILES["poly5"][0](s_, Dh, tf)
            T, dT, ddT = s.period(hoist.position(t) + s.start[1])
            return T, dT * dl, ddT * dl**2 + dT * ddl

        return TwoDriveMove(VaryingShapedProfile("poly5", D, tf - T_end, A, c, period, tf,
                                                 name="ZVD, instantaneous length"), hoist)

    tf, move = _scan(build, max(T_end, 2 * math.sqrt(abs(D) / s.u_max[0])), s.u_max, "(c)")
    return move, {"period_s": [float(s.period(s.start[1])[0]), T_end],
                  "design_length_m": "l(t)"}


class PlanMove:
    """A plan as ``TwoDriveMove`` is used here: (T, 2) references, its duration, peaks."""

    def __init__(self, plan):
        self.plan = plan
        self.duration = float(plan.duration)
        self.breakpoints = np.asarray(plan.v_poly.x, float)  # the mesh (compiled steps)
        self._scalar = plan_reference(plan)

    def accel(self, t):
        t = np.asarray(t, float)
        inside = ((t >= 0) & (t <= self.duration))[..., None]
        return np.where(inside, self.plan.v_poly(np.clip(t, 0.0, self.duration)), 0.0)

    def __call__(self, t):
        if np.ndim(t) == 0:
            return self._scalar(float(t))
        return self.accel(t)

    def cable(self, t, l0):
        t = np.clip(np.asarray(t, float), 0.0, self.duration)
        return self.plan.state_spline(t)[..., 7]

    def peaks(self):
        t = np.arange(0.0, self.duration + PEAK_DT / 2, PEAK_DT)
        return np.max(np.abs(self.accel(t)), axis=0)


def robust_plan(s: Setup, duration, planner=None):
    """(d): the planner's plan robust to L2 within the bounds, in ``duration`` s."""
    from ..planning.planner import Planner
    sc = s.sc
    plan = (planner or Planner()).plan(
        s.plant, s.params, start=s.start, goal=s.goal, duration=duration, robust=("L2",),
        beta=sc.beta, gamma=sc.gamma, cost_form=sc.cost_form, u_max=tuple(s.u_max),
        input_weights=sc.input_weights)
    if not plan.success:
        raise PlanningError(f"hoist comparison, robust plan in {duration:g} s: {plan.message}")
    return PlanMove(plan), {"effort": float(plan.effort), "message": plan.message}


def shortest_robust(s: Setup, upper, planner=None):
    """The shortest robust plan within the bounds, to 1 ms and at most ``upper`` s
    (``planning.shortest_move.shortest_plan``).  (move, info with the plans solved, the
    longest duration refused and how)."""
    from ..planning.planner import Planner
    from ..planning.shortest_move import shortest_plan
    sc = s.sc
    found = shortest_plan(planner or Planner(), s.plant, s.params, u_max=tuple(s.u_max),
                          start=s.start, goal=s.goal, robust=("L2",), beta=sc.beta,
                          gamma=sc.gamma, cost_form=sc.cost_form,
                          input_weights=sc.input_weights, t_max=upper)
    if not found.success:
        raise PlanningError(f"hoist comparison, shortest robust plan: {found.message}")
    return PlanMove(found.plan), {"effort": float(found.plan.effort),
                                  "message": found.plan.message,
                                  "plans_tried": found.evaluations,
                                  "refused_s": found.refused, "refused_by": found.refused_by}


# --------------------------------------------------------------------------- evaluation
def perturbations(params, l_goal):
    """(label, parameter dict) of the nominal plant and of each perturbed one."""
    out = [("nominal", dict(params))]
    for name in RELATIVE:
        for f in FACTORS:
            out.append((f"{name} x{f:g}", {**params, name: params[name] * f}))
    for f in FACTORS:
        d = round((f - 1.0) * l_goal, 12)
        out.append((f"dL {d:+g} m", {**params, "dL": params["dL"] + d}))
    return out


@dataclass
class Strategy:
    key: str
    label: str
    move: object
    info: dict
    t: np.ndarray = None
    sway: np.ndarray = None          # (N, T) over the parameter sets
    figures: list = None             # per parameter set: MoveFigures


class HoistComparison:
    """Builds the four strategies (``run``), evaluates them on every parameter set."""

    def __init__(self, u_max=None, planner=None, dt=1e-3):
        self.sc = load_scenario("hoist")
        self.plant = self.sc.plant()
        u_max = DEFAULT_U_MAX if u_max is None else tuple(float(u) for u in u_max)
        if len(u_max) == 1:
            u_max = (u_max[0], u_max[0])
        if len(u_max) != 2 or min(u_max) <= 0 or not all(map(math.isfinite, u_max)):
            raise InputError("--u-max", f"the hoist comparison takes one or two positive "
                                        f"bounds (cart, cable), got {list(u_max)}")
        params = dict(self.plant.parameter_dict(self.plant.parameter_vector(self.sc.parameters)))
        self.setup = Setup(self.plant, params, tuple(self.sc.start), tuple(self.sc.goal),
                           u_max, self.sc)
        self.sets = perturbations(params, self.sc.goal[1])
        self.P = np.array([self.plant.parameter_vector(p) for _, p in self.sets])
        self.planner, self.dt = planner, dt
        self.strategies: list[Strategy] = []

    def build(self):
        s = self.setup
        out = []
        for key, fun in (("a", hoist_then_travel), ("b", together_constant),
                         ("c", together_varying)):
            move, info = fun(s)
            out.append(Strategy(key, LABELS[key], move, info))
        equal = out[1].move.duration
        move, info = robust_plan(s, equal, self.planner)
        out.append(Strategy("robust", LABELS["robust"], move,
                            {**info, "duration_rule": "the total time of (b)"}))
        move, info = shortest_robust(s, equal, self.planner)
        out.append(Strategy("robust-shortest", LABELS["robust-shortest"], move,
                            {**info, "duration_rule": "the shortest to 1 ms"}))
        self.strategies = out
        return out

    def simulate(self, move):
        """(t, sway (N, T)) of ``move`` on every parameter set (``simulate_compiled``:
        fixed DOP853 steps on the 1 ms output grid joined with the move's breakpoints)."""
        plant, out = self.plant, []
        for p in self.P:
            sim = simulate_compiled(plant, p, move, move.duration,
                                    t_end=move.duration + WINDOW,
                                    x0=plant.rest_state(self.setup.start, p), dt=self.dt,
                                    breakpoints=move.breakpoints)
            out.append(plant.sway_numeric(sim.x.T, "physical", p))
        return sim.t, np.array(out)

    def run(self, progress=None):
        for st in self.build():
            st.t, st.sway = self.simulate(st.move)
            st.figures = [sway_figures(st.t, s, st.move.duration, WINDOW) for s in st.sway]
            if progress:
                progress(st.label)
        return self

    # ------------------------------------------------------------------ rows
    def rows(self) -> list[dict]:
        out = []
        for st in self.strategies:
            nom = st.figures[0]
            residuals = {lab: f.residual_peak * 1e3 for (lab, _), f in
                         zip(self.sets[1:], st.figures[1:])}
            worst = max(residuals, key=residuals.get)
            peaks = st.move.peaks()
            out.append({
                "strategy": st.key, "label": st.label,
                "total_time_s": st.move.duration,
                "v_cart_max": float(peaks[0]), "v_hoist_max": float(peaks[1]),
                "u_max": list(self.setup.u_max),
                "residual_peak_mm": nom.residual_peak * 1e3,
                "transient_peak_mm": nom.transient_peak * 1e3,
                "residual_peak_perturbed_mm": residuals,
                "transient_peak_worst_mm": max(f.transient_peak for f in st.figures) * 1e3,
                "worst_residual_mm": residuals[worst], "worst_perturbation": worst,
                "residual_window_s": WINDOW, **_plain(st.info)})
        return out

    def markdown(self) -> str:
        from .tables import hoist_table
        return hoist_table(self)


def _plain(info):
    return {k: (float(v) if isinstance(v, (np.floating, float)) else v)
            for k, v in info.items()}
