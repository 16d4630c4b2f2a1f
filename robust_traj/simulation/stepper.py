"""Fixed-step integration of a plant for a simulator that runs in (scaled) real time.

``advance(x, c, h)`` integrates ``x' = f(x, v(s), p)`` over one interval of length h with
``v(s) = c0 + c1 s + c2 s^2 + c3 s^3`` (the cubic of ``trajectory.SampledReference``; for
a plant of several inputs one cubic per input, ``trajectory.rebuild.JointsReference``) by
``m`` classical Runge-Kutta steps.  ``m`` is chosen so that each step satisfies
``h_step * rho <= STEP_RHO`` with ``rho`` the spectral radius of the Jacobian at rest (the
actuator lag ``1/tau`` or the highest beam mode): well inside RK4's stability region and
accurate to about 1e-6 of the response.  The compiled unit is a block of ``B <= MAX_BLOCK``
steps of size ``dt`` from local time ``s0`` (one CasADi SX expression per B, compiled to C
and cached on disk): ``m <= MAX_BLOCK`` is one call; a longer interval takes
``ceil(m / MAX_BLOCK)`` calls of ``MAX_BLOCK`` steps.  So any sample period needs at most
``MAX_BLOCK`` compiled functions per plant structure (unrolling all m steps of a 20 ms
interval of the crane, m = 100, took about a minute to compile).
"""
from __future__ import annotations

import math
import threading

import casadi as ca
import numpy as np

from ..models.base import SYMBOLIC, Plant
from ..native.codegen import compile_functions

STEP_RHO = 0.1
MAX_BLOCK = 8

_ADVANCE: dict = {}  # (plant name, structure, m) -> compiled function; parameters are inputs
_ADVANCE_LOCK = threading.Lock()


def advance_function(plant: Plant, m: int) -> ca.Function:
    """``block(x, c, s0, dt, p)``: ``m`` RK4 steps of size ``dt`` from local time ``s0``
    under the cubic ``c`` (a plant of several inputs: one cubic per input, ``c`` their
    4 n coefficients one input after the other), built and compiled once per plant
    structure (the parameters are an input), cached on disk (native.codegen);
    interpreted when there is no compiler."""
    if not 1 <= m <= MAX_BLOCK:
        raise ValueError(f"a block has 1..{MAX_BLOCK} steps, got {m}")
    n = plant.n_inputs
    key = (plant.name, plant.structure, m)
    with _ADVANCE_LOCK, SYMBOLIC:
        if key not in _ADVANCE:
            f = ca.Function("f", [plant.x, plant.v, plant.p], [plant.f])
            x0 = ca.SX.sym("x", plant.n_states)
            c = ca.SX.sym("c", 4 * n)
            s0 = ca.SX.sym("s0")
            dt = ca.SX.sym("dt")
            p = ca.SX.sym("p", plant.p.numel())
            if n == 1:
                v = lambda s: c[0] + s * (c[1] + s * (c[2] + s * c[3]))
            else:  # input k's cubic is c[4k .. 4k + 3]
                v = lambda s: ca.vertcat(*(
                    c[4 * k] + s * (c[4 * k + 1] + s * (c[4 * k + 2] + s * c[4 * k + 3]))
                    for k in range(n)))
            x = x0
            for i in range(m):
                s = s0 + i * dt
                k1 = f(x, v(s), p)
                k2 = f(x + dt / 2 * k1, v(s + dt / 2), p)
                k3 = f(x + dt / 2 * k2, v(s + dt / 2), p)
                k4 = f(x + dt * k3, v(s + dt), p)
                x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            fun = ca.Function(f"block{m}", [x0, c, s0, dt, p], [x], {"cse": True})
            (fun,), _ = compile_functions([fun], f"{plant.name}_{plant.n_states}_block{m}")
            _ADVANCE[key] = fun
        return _ADVANCE[key]


def blocks(m: int) -> tuple[int, int]:
    """(calls, steps per call) covering at least ``m`` steps with blocks of at most
    ``MAX_BLOCK`` steps."""
    if m <= MAX_BLOCK:
        return 1, m
    return math.ceil(m / MAX_BLOCK), MAX_BLOCK


class FixedStepPlant:
    """A plant with fixed parameters, stepped interval by interval."""

    def __init__(self, plant: Plant, pvals):
        self.plant = plant
        self.pvals = np.asarray(pvals, float)
        J = np.array(plant.rest_jacobian()(plant.rest_state(plant.home, self.pvals),
                                           np.zeros(plant.n_inputs), self.pvals))
        self.rho = float(np.max(np.abs(np.linalg.eigvals(J)))) or 1.0
        self._functions = {}

    def substeps(self, h: float) -> int:
        return max(1, math.ceil(h * self.rho / STEP_RHO))

    def _function(self, m: int):
        """(buffer, evaluate, x, c, s0, dt, p, out) for blocks of ``m`` steps: the compiled
        function bound to this instance's numpy buffers (CasADi's buffer API: no
        conversion per call)."""
        if m not in self._functions:
            pl = self.plant
            buf, evaluate = advance_function(pl, m).buffer()
            arrays = (np.zeros(pl.n_states), np.zeros(4 * pl.n_inputs), np.zeros(1), np.zeros(1),
                      self.pvals.copy(), np.zeros(pl.n_states))
            for i, a in enumerate(arrays[:5]):
                buf.set_arg(i, memoryview(a))
            buf.set_res(0, memoryview(arrays[5]))
            self._functions[m] = (buf, evaluate, *arrays)
        return self._functions[m]

    def _bind(self, x, coefficients, h: float):
        """Load ``x`` and the cubic into the buffers of the block function for an
        interval of length ``h``; returns (evaluate, s0 buffer, out, calls, block span)."""
        calls, m = blocks(self.substeps(h))
        _, evaluate, xb, cb, sb, db, _, out = self._function(m)
        xb[:] = x
        cb[:] = coefficients
        dt = h / (calls * m)
        db[0] = dt
        return evaluate, xb, sb, out, calls, m * dt

    def advance(self, x, coefficients, h: float, s0: float = 0.0) -> np.ndarray:
        """The state after the segment [s0, s0 + h] (local time of the cubic
        ``coefficients``)."""
        evaluate, xb, sb, out, calls, span = self._bind(x, coefficients, h)
        sb[0] = s0
        evaluate()
        for j in range(1, calls):
            xb[:] = out
            sb[0] = s0 + j * span
            evaluate()
        return out.copy()

    def advance_at_rest(self, x, h: float, n: int) -> np.ndarray:
        """The states after each of ``n`` steps of length ``h`` with the reference at
        zero, shape (n, n_states): ``advance(x, 0, h)`` n times, without the per-call
        set-up."""
        evaluate, xb, sb, out, calls, span = self._bind(x, 0.0, h)
        states = np.empty((n, len(xb)))
        for i in range(n):
            for j in range(calls):
                sb[0] = j * span
                evaluate()
                xb[:] = out
            states[i] = out
        return states
