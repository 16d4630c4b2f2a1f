"""Flexible cantilever carried by a cart (2023 paper, Sect. 5): Euler-Bernoulli finite
elements, clamped on the cart, with a tip mass.

Each element of length le = L/n has the textbook cubic-Hermite matrices (dofs w1, th1,
w2, th2):

    K_e = EI/le^3 [[12, 6le, -12, 6le], [6le, 4le^2, -6le, 2le^2],
                   [-12, -6le, 12, -6le], [6le, 2le^2, -6le, 4le^2]]
    M_e = rho A le/420 [[156, 22le, 54, -13le], [22le, 4le^2, 13le, -3le^2],
                        [54, 13le, 156, -22le], [-13le, -3le^2, -22le, 4le^2]]

with I = b h^3 / 12 (h the thickness in the bending plane) and A = b h; the tip mass m_p
adds to the last lateral dof.  Absolute lateral motion is y + w, so with the free dofs
u (the clamped node removed) T = 1/2 (u' + J y')^T M (u' + J y') and

    M_ff u'' + K_ff u = -c y'',   c = M[free, :] J   (J = 1 on every lateral dof)

(2023 paper, Eq. 38).  State ``x = [u, u', y, y', a]``; the sway is the tip deflection.

``forcing="clamped"`` builds the coupling from the clamped matrices instead,
``c = M_ff J_f``: Eq. 38's ``M u'' + K u = -M J y''`` read with M and J both reduced to
the free dofs.  It drops the inertia coupling between the free dofs and the clamped node
(which moves with the cart), so the inertial load is too small (one element: static tip
compliance 12.64 instead of the exact rho A L^4 / 8EI + m_p L^3 / 3EI = 15.52 mm per
m/s^2, a factor 0.8145) while every natural frequency stays the same.  On one element it
reproduces the paper's tabulated transient sway (Table 4) within 0.5 % for the TPBVP rows;
the default ``"consistent"`` is the physically right model.

``modes=k`` (k >= 1) plans on a reduced model of the same n-element beam: its k lowest
clamped modes at the nominal parameters plus a static-correction vector, the full mass,
stiffness and coupling expressions projected onto that basis (``models.modal``; fixed at
the default parameters but for its rotation rows, scaled by L0 / L so that its shapes
follow the beam's length), so the reduced model is still an exact function of every
parameter.  Its state is
``[q, q', y, y', a]`` with ``q`` the k modal coordinates and the static one (``q1 ..
qk, qs``); the tip sway is reconstructed through the basis.  ``modes=0`` (the default)
is the full model.

Damping (opt-in, ``Beam(damping=True)``, ``model_options: {damping: true}``): Rayleigh
damping of the elastic coordinates, ``C = c_M M_ff + c_K K_ff``,

    M_ff u'' + C u' + K_ff u = -c y'',

parameters ``c_M`` (1/s) and ``c_K`` (s), nominal 0, after the others.  ``c_K K`` is
Kelvin-Voigt material damping (stress ``E (eps + c_K eps')``, bending moment
``EI (kappa + c_K kappa')`` of the curvature kappa), what a metal or composite beam
mostly has; ``c_M M`` a viscous force ``c_M`` times the mass (beam and tip) on the velocity
relative to the cart.  Both act on the deformation only (the cart's rigid motion is the
drive's), so with the cart at rest the energy ``1/2 u'^T M u' + 1/2 u^T K u`` falls at the
rate ``u'^T C u'``.  Why Rayleigh rather than a dashpot per node: it is mesh-independent
(the same ``c_M``, ``c_K`` on one element or five, and through the modal reduction, where
``T^T C T = c_M M_r + c_K K_r``), it keeps the undamped mode shapes, and its modal ratios
are the textbook ``zeta_k = c_M / (2 omega_k) + c_K omega_k / 2``: the ratios a user
measures on the two lowest modes give the two values (``models.modes.damping_for_ratios``).
Without the option the model is the undamped one, expressions, parameters and
``structure`` unchanged.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .base import DAMPING, LENGTH, MASS, SECTION, TAU, Parameter, Plant, SwayOutput, lag_chain
from .modal import project, reduction_basis

MODULUS = (1e6, 1e12)  # Pa: from soft rubber to diamond
DENSITY = (10.0, 25000.0)  # kg/m^3: from foam to osmium

PARAMETERS = (
    Parameter("E", 70e9, "Pa", "Young's modulus", *MODULUS),
    Parameter("rho", 3500.0, "kg/m^3", "density (3500 reproduces the paper's 1.53/14.34 Hz; "
                                        "textbook aluminium is 2700)", *DENSITY),
    Parameter("L", 0.915, "m", "beam length", *LENGTH),
    Parameter("b", 0.023, "m", "cross-section width", *SECTION),
    Parameter("h", 0.002, "m", "cross-section thickness in the bending plane", *SECTION),
    Parameter("m_p", 0.010, "kg", "tip mass (0: none)", 0.0, MASS[1], kind="nonnegative"),
    Parameter("tau", 0.020, "s", "drive time constant (first-order lag)", *TAU),
)

# the opt-in Rayleigh damping (``Beam(damping=True)``): C = c_M M_ff + c_K K_ff
DAMPING_PARAMETERS = (
    Parameter("c_M", 0.0, "1/s", "mass-proportional (Rayleigh) damping of the deflection "
              "relative to the cart", *DAMPING, kind="nonnegative"),
    Parameter("c_K", 0.0, "s", "stiffness-proportional (Rayleigh, Kelvin-Voigt material) "
              "damping", *DAMPING, kind="nonnegative"),
)

FORCINGS = ("consistent", "clamped")


def element_matrices(E, rho, L, b, h, m_p, n, lib=np, forcing="consistent"):
    """Assembled clamped (free-dof) mass and stiffness matrices and the coupling c
    (``forcing``: module docstring)."""
    le = L / n
    EI = E * b * h**3 / 12.0
    rA = rho * b * h
    ke = [[12, 6 * le, -12, 6 * le], [6 * le, 4 * le**2, -6 * le, 2 * le**2],
          [-12, -6 * le, 12, -6 * le], [6 * le, 2 * le**2, -6 * le, 4 * le**2]]
    me = [[156, 22 * le, 54, -13 * le], [22 * le, 4 * le**2, 13 * le, -3 * le**2],
          [54, 13 * le, 156, -22 * le], [-13 * le, -3 * le**2, -22 * le, 4 * le**2]]
    nd = 2 * (n + 1)
    if lib is np:
        K = np.zeros((nd, nd))
        M = np.zeros((nd, nd))
    else:
        K = ca.SX.zeros(nd, nd)
        M = ca.SX.zeros(nd, nd)
    for e in range(n):
        for i in range(4):
            for j in range(4):
                K[2 * e + i, 2 * e + j] += EI / le**3 * ke[i][j]
                M[2 * e + i, 2 * e + j] += rA * le / 420.0 * me[i][j]
    M[nd - 2, nd - 2] += m_p
    J = np.zeros(nd)
    J[0::2] = 1.0
    if forcing == "clamped":  # M_ff J_f
        rows, J = M[2:, 2:], J[2:]
    else:  # M[free, :] J
        rows = M[2:, :]
    c = rows @ J if lib is np else ca.mtimes(rows, ca.DM(J))
    return M[2:, 2:], K[2:, 2:], c


def _check_options(elements, forcing, modes) -> int:
    """The element count, after checking the structural options (InputError naming one)."""
    from ..errors import InputError
    if int(elements) != elements or elements < 1:
        raise InputError("elements", f"must be a whole number >= 1, got {elements!r}")
    if forcing not in FORCINGS:
        raise InputError("forcing", f"one of {', '.join(FORCINGS)}, got {forcing!r}")
    n = int(elements)
    if isinstance(modes, bool) or int(modes) != modes or not 0 <= modes < 2 * n:
        raise InputError("modes", f"a whole number from 0 (the full model) to {2 * n - 1} "
                                  f"(the {n}-element beam has {2 * n} dofs), got {modes!r}")
    return n


class Beam(Plant):
    name = "beam"
    joint_names = ("beam_cart",)
    cost_sway = "tip"

    def __init__(self, elements: int = 1, lag: bool = True, forcing: str = "consistent",
                 modes: int = 0, damping: bool = False):
        n = _check_options(elements, forcing, modes)
        self.elements, self.lag, self.forcing, self.modes = n, lag, forcing, int(modes)
        self.damping = bool(damping)
        self.structure = ("beam", n, lag) if forcing == "consistent" else \
            ("beam", n, lag, forcing)
        self.basis = None  # full model: u itself
        if self.modes:
            self.structure += ("modes", self.modes)
            nominal = [q.nominal for q in PARAMETERS[:6]]
            self.basis = reduction_basis(*element_matrices(*nominal, n, forcing=forcing),
                                         self.modes)
        if self.damping:
            self.structure += ("damping",)
        self.parameters = (PARAMETERS if lag else PARAMETERS[:-1]) + \
            (DAMPING_PARAMETERS if self.damping else ())
        self._c = len(PARAMETERS) if lag else len(PARAMETERS) - 1  # c_M's entry in p
        self.damping_parameters = ("c_M", "c_K") if self.damping else ()
        self.p = ca.SX.sym("p", len(self.parameters))
        E, rho, L, b, h, m_p = (self.p[i] for i in range(6))
        tau = self.p[6] if lag else None
        M, K, c = element_matrices(E, rho, L, b, h, m_p, n, lib=ca, forcing=forcing)
        if self.basis is None:
            names = []
            for node in range(1, n + 1):
                names += [f"w{node}", f"r{node}"]
            self._tip = np.eye(2 * n)[2 * n - 2]
        else:
            M, K, c = project(self._basis_at(L, lib=ca), M, K, c, lib=ca)
            names = [f"q{i}" for i in range(1, self.modes + 1)]
            names += ["qs"] * (self.basis.shape[1] - self.modes)
            self._tip = self.basis[2 * n - 2]
        nd = self._nd = len(names)
        u = ca.SX.sym("u", nd)
        du = ca.SX.sym("du", nd)
        y, dy = ca.SX.sym("y"), ca.SX.sym("dy")
        self.v = ca.SX.sym("v")
        a, chain_x, chain_f = lag_chain(lag, self.v, tau)
        if self.damping:  # M^-1 C u' = c_M u' + c_K M^-1 K u'
            cM, cK = self.p[self._c], self.p[self._c + 1]
            ddu = -ca.solve(M, ca.mtimes(K, u + cK * du) + c * a) - cM * du
        else:
            ddu = -ca.solve(M, ca.mtimes(K, u) + c * a)
        self.x = ca.vertcat(u, du, y, dy, *chain_x)
        self.f = ca.vertcat(du, ddu, dy, a, *chain_f)
        self.state_names = tuple(names + ["d" + s for s in names] + ["y", "dy"]
                                 + (["a"] if lag else []))
        self.position_index, self.velocity_index = 2 * nd, 2 * nd + 1
        self.input_index = 2 * nd + 2 if lag else None
        tip = u[nd - 2] if self.basis is None else ca.mtimes(ca.DM(self._tip).T, u)
        self.sways = {"tip": SwayOutput("tip", "m", "lateral tip deflection relative to the "
                                        "cart", tip)}
        self._cache = {}

    def _basis_at(self, L, lib=np):
        """The basis for beam length ``L`` (a number, or the symbol with ``lib=ca``):
        its rotation rows scaled by L0 / L, so that every basis vector keeps its shape
        along x / L.  The fixed nodal vectors would pair the nominal slopes with the new
        element length: with L at -20 % the reduced frequencies were off by 120 %, with
        the scaling by at most 1.3e-4 (L and m_p at +-20 %)."""
        rows = np.tile([0.0, 1.0], self.elements)[:, None]  # the rotation dofs
        ratio = PARAMETERS[2].nominal / L
        if lib is np:
            return self.basis * (1.0 + rows * (ratio - 1.0))
        T = ca.SX(ca.DM(self.basis))
        return T * (1.0 + ca.DM(np.repeat(rows, self.basis.shape[1], axis=1)) * (ratio - 1.0))

    def matrices(self, pvals):
        """Numeric (M^-1 K, M^-1 c) for parameter values ``pvals``."""
        key = tuple(float(q) for q in pvals[:6])
        if key not in self._cache:
            M, K, c = element_matrices(*key, self.elements, forcing=self.forcing)
            if self.basis is not None:
                M, K, c = project(self._basis_at(key[2]), M, K, c)
            self._cache = {key: (np.linalg.solve(M, K), np.linalg.solve(M, c))}
        return self._cache[key]

    def frequencies_hz(self, pvals=None) -> np.ndarray:
        """Natural frequencies of the clamped beam, in Hz (ascending)."""
        pvals = self.parameter_vector() if pvals is None else pvals
        A, _ = self.matrices(pvals)
        return np.sort(np.sqrt(np.linalg.eigvals(A).real)) / (2 * np.pi)

    def rhs_numeric(self, x, v, pvals):
        A, B = self.matrices(pvals)
        nd = self._nd
        a = x[2 * nd + 2] if self.lag else v
        out = np.empty(self.n_states)
        out[:nd] = x[nd:2 * nd]
        if self.damping:  # M^-1 C = c_M I + c_K M^-1 K
            cM, cK = pvals[self._c], pvals[self._c + 1]
            du = x[nd:2 * nd]
            out[nd:2 * nd] = -(A @ (x[:nd] + cK * du) + B * a) - cM * du
        else:
            out[nd:2 * nd] = -(A @ x[:nd] + B * a)
        out[2 * nd] = x[2 * nd + 1]
        out[2 * nd + 1] = a
        if self.lag:
            out[2 * nd + 2] = (v - a) / pvals[6]
        return out

    def batch_rhs(self, P):
        """``rhs_numeric`` vectorised over the columns of X (n, N) and P (n_params, N)."""
        P = np.asarray(P, float)
        mats = [self.matrices(P[:, k]) for k in range(P.shape[1])]
        A = np.stack([m[0] for m in mats])          # (N, nd, nd)
        B = np.stack([m[1] for m in mats]).T        # (nd, N)
        nd = self._nd
        inv_tau = 1.0 / P[6] if self.lag else None
        cM, cK = (P[self._c], P[self._c + 1]) if self.damping else (0.0, 0.0)

        def rhs(X, v):
            a = X[2 * nd + 2] if self.lag else v
            out = np.empty_like(X)
            out[:nd] = X[nd:2 * nd]
            if self.damping:
                dU = X[nd:2 * nd]
                out[nd:2 * nd] = -(np.einsum("kij,jk->ik", A, X[:nd] + cK * dU) + B * a) \
                    - cM * dU
            else:
                out[nd:2 * nd] = -(np.einsum("kij,jk->ik", A, X[:nd]) + B * a)
            out[2 * nd] = X[2 * nd + 1]
            out[2 * nd + 1] = a
            if self.lag:
                out[2 * nd + 2] = (v - a) * inv_tau
            return out
        return rhs

    def sway_numeric(self, x, name, pvals, reference=None):
        if name != "tip":
            raise KeyError(name)
        x = np.asarray(x)
        if self.basis is None:
            return x[self._nd - 2]
        return self._tip @ x[:self._nd]
