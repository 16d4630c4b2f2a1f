"""Common description of a plant: states, parameters, input, sway outputs.

Every model is written as CasADi expressions ``x' = f(x, v, p)`` (used to derive the
sensitivity, costate and Jacobian equations) plus a hand-written numeric right-hand side
(used by the simulators, checked against the CasADi one in the tests).

The actuated coordinate follows the reference ``v`` through a first-order lag
(2023 paper, Eq. 7): ``a' = (v - a) / tau``, with ``a`` the actual actuated acceleration
(or torque, for a torque-driven plant).  With ``lag=False`` the actuated input equals the
reference (``tau = 0``).
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError, check_number

# held while CasADi expressions of the plants are built or differentiated (not thread-safe)
SYMBOLIC = threading.RLock()

# physical ranges shared by the models (Parameter.minimum / maximum)
LENGTH = (1e-3, 1e3)  # m: a cable or beam from 1 mm to 1 km
SECTION = (1e-4, 10.0)  # m: a cross-section's width or thickness from 0.1 mm
MASS = (1e-3, 1e6)  # kg: from 1 g to 1000 t
GRAVITY = (0.1, 100.0)  # m/s^2: well below the Moon's 1.62 to well above Jupiter's 24.8
TAU = (1e-4, 10.0)  # s: a drive time constant from 0.1 ms
DAMPING = (0.0, 1e9)  # N m s/rad (or N s/m): a viscous damping coefficient, none allowed


@dataclass(frozen=True)
class Parameter:
    """A named physical parameter with its unit, nominal value and physical range.

    ``minimum`` and ``maximum`` bound the values a user may give (a request, a scenario
    file, the plant node's parameters, the CLI): physical values, with margin, far from
    the degenerate limits where the equations stop making sense (a 1e-9 m cable, a
    zero time constant) and the solver would only meet infs and NaNs.  ``kind`` is the
    model's own domain ("positive": > 0, "nonnegative": >= 0, "real": any finite value,
    an offset of either sign), what derived values (a prediction's value times 0.8) must
    keep."""

    name: str
    nominal: float
    unit: str
    description: str
    minimum: float
    maximum: float
    kind: str = "positive"  # the model's domain: "positive" (> 0), "nonnegative" (>= 0)
    #                         or "real" (any finite value)

    def __post_init__(self):
        if self.kind not in ("positive", "nonnegative", "real"):
            raise ValueError(f"{self.name}: unknown parameter kind {self.kind!r}")

    @property
    def range_text(self) -> str:
        return f"from {self.minimum:g} to {self.maximum:g} {self.unit}"

    def check(self, value, field: str | None = None) -> float:
        """``value`` as a float within [minimum, maximum], else InputError naming
        ``field`` (default: the parameter's name) and the valid range."""
        field = field or self.name
        value = check_number(field, value, what=self.description)
        note = f"{self.description}; {self.range_text}"
        if value < self.minimum:
            raise InputError(field, f"must be >= {self.minimum:g} {self.unit} ({note}), "
                                    f"got {value:g}")
        if value > self.maximum:
            raise InputError(field, f"must be <= {self.maximum:g} {self.unit} ({note}), "
                                    f"got {value:g}")
        return value

    def check_domain(self, value, field: str | None = None) -> float:
        """``value`` as a finite float in the model's domain (``kind``), not necessarily
        in the physical range: for values derived from checked ones."""
        return check_number(field or self.name, value, positive=self.kind == "positive",
                            nonnegative=self.kind == "nonnegative", what=self.description)


@dataclass(frozen=True)
class SwayOutput:
    """A sway measure: ``expr(x, p)`` in ``unit``; ``label`` says what it measures."""

    name: str
    unit: str
    label: str
    expr: ca.SX


class Plant:
    """A plant model.  Subclasses set the attributes below in ``__init__``.

    Attributes
    ----------
    name, structure : model name and a hashable key of everything structural
        (element count, lag on/off): two plants with equal ``structure`` share the
        same CasADi expressions, differing only in runtime parameter values.
    parameters : tuple of Parameter, in the order of the symbolic vector ``p``.
    state_names : names of the entries of ``x``.
    x, v, p, f : CasADi SX symbols and the right-hand side expression.
    sways : dict of SwayOutput; ``cost_sway`` names the one used in the cost.
    position_index, velocity_index : entries of the actuated position and velocity.
    input_index : entry of the lagged actuated input (None without lag).
    n_inputs : the number of references (entries of ``v``), one per actuated coordinate;
        ``actuated`` gives each one's (position, velocity, lagged input) entries.
    home : the rest position where code needs some rest state (the Jacobian at rest, a
        default start): 0.0, or one value per actuated coordinate.
    """

    name: str
    structure: tuple
    parameters: tuple
    state_names: tuple
    x: ca.SX
    v: ca.SX
    p: ca.SX
    f: ca.SX
    sways: dict
    cost_sway: str
    position_index: int
    velocity_index: int
    input_index: int | None
    input_name: str = "acceleration reference"
    input_unit: str = "m/s^2"
    position_unit: str = "m"
    lag: bool = True
    n_inputs: int = 1  # entries of the reference v: one per actuated coordinate
    home = 0.0  # the rest position used where some rest state is needed
    joint_names: tuple = ("actuated",)  # the actuated joints' names, one per input
    # True when the dynamics depend on where the actuated coordinates are (the hoist's
    # cable length): the linearisation at rest at the start does not describe a move, and
    # the robust end conditions are decided along one (``planning.linearised_along``)
    position_dependent: bool = False
    # the viscous damping parameters of an opt-in damped model (the crane's and the hoist's
    # c1, c2, the joint's c, the beam's Rayleigh c_M, c_K), whose
    # values ``models.modes.damping_for_ratios`` finds for given modal damping ratios
    damping_parameters: tuple = ()

    @property
    def actuated(self) -> tuple:
        """(position entry, velocity entry, lagged-input entry or None) of each actuated
        coordinate, in the order of the entries of ``v``."""
        return ((self.position_index, self.velocity_index, self.input_index),)

    @property
    def input_names(self) -> tuple:
        """What each entry of ``v`` is (``input_name`` for a single input)."""
        return (self.input_name,)

    @property
    def input_units(self) -> tuple:
        """The unit of each entry of ``v`` (``input_unit`` for a single input)."""
        return (self.input_unit,)

    # ----------------------------------------------------------------- parameters
    @property
    def parameter_names(self) -> list[str]:
        return [q.name for q in self.parameters]

    def nominal_parameters(self) -> dict[str, float]:
        return {q.name: q.nominal for q in self.parameters}

    def parameter(self, name: str) -> Parameter:
        for q in self.parameters:
            if q.name == name:
                return q
        raise InputError(name, f"unknown parameter of the {self.name} model; "
                               f"known: {', '.join(self.parameter_names)}")

    def parameter_vector(self, values: dict | None = None, bounded: bool = True,
                         field: str = "{}") -> np.ndarray:
        """Nominal values with ``values`` overriding them, in the order of ``p``, each
        checked against its physical range (``Parameter.check``; InputError naming
        ``field.format(name)``), or only against the model's domain with ``bounded``
        False (values derived from checked ones, e.g. a prediction's value * 0.8)."""
        values = dict(values or {})
        for key in values:
            self.parameter(key)  # raises on unknown names
        return np.array([(q.check if bounded else q.check_domain)(
            values.get(q.name, q.nominal), field.format(q.name)) for q in self.parameters])

    def parameter_dict(self, vector) -> dict[str, float]:
        return dict(zip(self.parameter_names, map(float, vector)))

    # ----------------------------------------------------------------- states
    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def rest_state(self, position: float, pvals=None) -> np.ndarray:
        """The state at rest with the actuated coordinate at ``position``."""
        x = np.zeros(self.n_states)
        x[self.position_index] = position
        return x

    def min_input_bound(self, distance: float, tf: float, pvals) -> float:
        """Smallest |v| bound with which any rest-to-rest move of ``distance`` in ``tf``
        is possible (bang-bang double integrator, ignoring the sway): 4 |D| / tf^2."""
        return 4.0 * abs(distance) / tf**2

    def min_duration(self, distance: float, speed_max: float, u_max, pvals) -> float:
        """Duration below which no rest-to-rest move of ``distance`` keeps |x'| <= speed_max
        (and |v| <= u_max, None: unbounded): the rigid bang-coast-bang time
        |D| / V + V / A, or 2 sqrt(|D| / A) when the speed bound is not reached; |D| / V
        without an input bound.  The actuated acceleration follows v through the lag,
        so |x''| <= u_max too."""
        D = abs(distance)
        if u_max is None:
            return D / speed_max
        if D * u_max <= speed_max**2:
            return 2.0 * math.sqrt(D / u_max)
        return D / speed_max + speed_max / u_max

    def guess_states(self, pos, vel, acc, pvals):
        """States of a rigid move (arrays of positions, speeds and accelerations of the
        actuated coordinate) with the unactuated coordinates at rest: the TPBVP guess."""
        X = np.zeros((len(pos), self.n_states))
        X[:, self.position_index] = pos
        X[:, self.velocity_index] = vel
        if self.input_index is not None:
            X[:, self.input_index] = self.guess_input(acc, pvals)
        return X

    def guess_input(self, acc, pvals):
        """The actuated input of a rigid move with acceleration ``acc``."""
        return acc

    def coordinates(self) -> list[tuple[str, int, int]]:
        """(name, position entry, velocity entry) of every mechanical coordinate: the
        unactuated block ``[q; q']`` first in ``x``, then the actuated ``(y, y')`` of a
        lag chain; a torque-driven plant's coordinates are all in the block."""
        if self.position_index >= 2 and self.position_index % 2 == 0 and \
                self.velocity_index == self.position_index + 1:
            m = self.position_index // 2
            pairs = [(self.state_names[i], i, m + i) for i in range(m)]
            return pairs + [(self.state_names[self.position_index], self.position_index,
                             self.velocity_index)]
        m = self.velocity_index - self.position_index
        return [(self.state_names[i], i, m + i) for i in range(m)]

    def cached_function(self, key, build) -> ca.Function:
        """The CasADi function ``build()`` makes from this plant's expressions, built once
        per ``key`` under ``SYMBOLIC`` (CasADi's symbolic graphs are not thread-safe: two
        threads differentiating one plant's expressions at once crashed the process)."""
        cache = self.__dict__.setdefault("_symbolic_cache", {})
        fun = cache.get(key)
        if fun is None:
            with SYMBOLIC:
                fun = cache.get(key)
                if fun is None:
                    fun = cache[key] = build()
        return fun

    def rest_jacobian(self) -> ca.Function:
        """(x, v, p) -> df/dx, built once (``cached_function``)."""
        return self.cached_function("rest_jacobian", lambda: ca.Function(
            "rest_jacobian", [self.x, self.v, self.p], [ca.jacobian(self.f, self.x)]))

    def rest_rate(self, pvals) -> float:
        """The spectral radius of the Jacobian at rest (rad/s): the model's fastest mode or
        lag, what a fixed-step re-simulation's step count grows with."""
        jac = self.rest_jacobian()
        pvals = np.asarray(pvals, float)
        J = np.array(jac(self.rest_state(self.home, pvals), 0.0, pvals))
        return float(np.max(np.abs(np.linalg.eigvals(J))))

    def frequency_shift(self, sway: str, amplitude: float, pvals) -> float:
        """The relative rise of a mode's natural frequency at a free vibration of
        ``amplitude`` of sway ``sway`` over the linearised one, where the model knows it
        (the joint's hardening spring); 0 here: the crane's pendulum falls by only
        ``theta^2 / 16``, below what ``bags.identify``'s frequency floor allows for."""
        return 0.0

    # ----------------------------------------------------------------- numerics
    def rhs_numeric(self, x: np.ndarray, v: float, pvals: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def batch_rhs(self, P):
        """``rhs(X, v)`` for N copies of the plant at once: X (n_states, N), parameter
        values P (n_params, N) fixed for the copies, v a scalar; returns (n_states, N).
        The default maps the CasADi ``f``; models override it with numpy."""
        P = np.asarray(P, float)
        f = self.function().map(P.shape[1])
        return lambda X, v: np.asarray(f(X, v, P))

    def sway_numeric(self, x: np.ndarray, name: str, pvals, reference=None) -> np.ndarray:
        """Sway ``name`` for states ``x`` of shape (n,) or (n, T)."""
        raise NotImplementedError

    def function(self) -> ca.Function:
        """``f(x, v, p)`` as a CasADi function (built once, ``cached_function``)."""
        return self.cached_function("f", lambda: ca.Function(
            f"{self.name}_f", [self.x, self.v, self.p], [self.f]))


def lag_chain(lag: bool, v: ca.SX, tau: ca.SX | None):
    """Actuated chain states and derivatives.

    Returns (a, extra_states, extra_rhs): ``a`` the actual actuated input, equal to ``v``
    without lag, else the state ``a`` with ``a' = (v - a) / tau``.
    """
    if not lag:
        return v, [], []
    a = ca.SX.sym("a")
    return a, [a], [(v - a) / tau]


def lagrange_unactuated(q, dq, T, V, n_act=1):
    """Accelerations of the unactuated coordinates q[n_act:] for given actuated ones.

    Returns (M_uu, M_ua, c) with M_uu qu'' + M_ua qa'' + c = 0: the unactuated rows of
    d/dt dT/dq' - dT/dq + dV/dq = 0.
    """
    dT_ddq = ca.gradient(T, dq)
    M = ca.jacobian(dT_ddq, dq)
    c_all = ca.mtimes(ca.jacobian(dT_ddq, q), dq) - ca.gradient(T, q) + ca.gradient(V, q)
    u = slice(n_act, q.shape[0])
    a = slice(0, n_act)
    return M[u, u], M[u, a], c_all[u]
