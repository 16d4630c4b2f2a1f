"""Re-simulation through compiled code: the 8th-order Dormand-Prince tableau (DOP853's,
the method ``solve_ivp`` uses in ``simulate``) with fixed steps, a whole chunk of steps
per call of one compiled CasADi function.

The step grid is the output grid (every ``dt``) joined with the reference's breakpoints
(the plan's mesh nodes, where its piecewise quartic has a kink; the move's end, where it
jumps to zero), so no step crosses a discontinuity of the reference and every output time
is a step's end (no dense output).  Each grid interval is split into equal steps with
``h * rho <= RHO_STEP``, ``rho`` the spectral radius of the Jacobian at rest (the drive
lag 1/tau or the highest mode): for the crane (tau = 2 ms, dt = 0.25 ms) one step per
output interval, local error about (h rho)^9 / 9! ~ 1e-14 relative.  The reference is
evaluated in numpy at every stage time beforehand (vectorised), so the compiled function
takes the stage values as an input (for a plant of several inputs, the stages' input
vectors one after the other).  ``chunk(x0, V, h, p)`` maps the step over CHUNK steps
(CasADi ``mapaccum``), compiled to C and cached on disk like every other function
(``native.codegen``); without a compiler it runs interpreted (slower, same figures).

``test/test_startup.py`` checks the figures against ``simulate`` (solve_ivp, DOP853 at
rtol 1e-10 through the numpy right-hand side): they agree to 1e-6 relative.
"""
from __future__ import annotations

import threading

import casadi as ca
import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop

from ..models.base import SYMBOLIC, Plant
from ..native.codegen import compile_functions
from ..planning.sensitivities import augment

RHO_STEP = 0.25
CHUNK = 512
STAGES = _dop.N_STAGES  # 12
_A, _B, _C = _dop.A[:STAGES, :STAGES], _dop.B, _dop.C[:STAGES]

_CHUNKS: dict = {}
_BUILDING: dict = {}  # per-structure locks
_LOCK = threading.Lock()


def _chunk_function(name: str, x: ca.SX, v: ca.SX, p: ca.SX, f: ca.SX) -> ca.Function:
    """CHUNK fixed DOP853 steps of x' = f(x, v, p): (x0, V (12 m x CHUNK), h (1 x CHUNK), p)
    -> the states after every step (n x CHUNK); a step with h = 0 leaves x unchanged.
    ``m`` is the number of inputs (entries of v): V's rows i m .. i m + m - 1 are stage i's."""
    rhs = ca.Function(f"{name}_f", [x, v, p], [f])
    n, m = x.shape[0], v.shape[0]
    # MX: the right-hand side's code once, called per stage (an SX expression of the
    # whole step runs about 25 % faster but takes gcc several seconds on a cold cache)
    X, V = ca.MX.sym("x", n), ca.MX.sym("v", STAGES * m)
    h, P = ca.MX.sym("h"), ca.MX.sym("p", p.shape[0])
    K = []
    for i in range(STAGES):
        xi = X
        for j in range(i):
            if _A[i, j] != 0.0:
                xi = xi + (h * float(_A[i, j])) * K[j]
        K.append(rhs(xi, V[i] if m == 1 else V[i * m:(i + 1) * m], P))
    xn = X + h * sum(float(_B[i]) * K[i] for i in range(STAGES) if _B[i] != 0.0)
    step = ca.Function(f"{name}_step", [X, V, h, P], [xn])
    return step.mapaccum(f"{name}_chunk", CHUNK, [0], [0])


def chunk_function(plant: Plant, robust=()) -> ca.Function:
    """The compiled chunk function of the plant (``robust`` empty) or of the plant with
    its sensitivities to ``robust``, built and compiled once per structure (one lock per
    structure: ``prepare`` compiles several at once)."""
    key = (plant.name, plant.structure, tuple(robust))
    fun = _CHUNKS.get(key)
    if fun is not None:
        return fun
    with _LOCK:
        lock = _BUILDING.setdefault(key, threading.Lock())
    with lock:
        fun = _CHUNKS.get(key)
        if fun is None:
            if robust:
                aug = augment(plant, robust)
                x, f = aug.x, aug.f
            else:
                x, f = plant.x, plant.f
            tag = "_".join((plant.name, str(x.shape[0]), *robust))
            with SYMBOLIC:
                fun = _chunk_function(f"sim_{tag}", x, plant.v, plant.p, f)
            (fun,), _ = compile_functions([fun], f"sim_{tag}_dop853")
            _CHUNKS[key] = fun
        return fun


def prepare(plant: Plant, variants) -> None:
    """Build (compile, on a cold cache: gcc in parallel) the chunk functions of
    ``variants`` (tuples of robust parameters; () the plant alone)."""
    todo = [r for r in variants if (plant.name, plant.structure, tuple(r)) not in _CHUNKS]
    def build(r):
        try:
            chunk_function(plant, r)
        except Exception:  # noqa: BLE001 - the simulation's own call raises it again
            pass

    threads = [threading.Thread(target=build, args=(r,)) for r in todo[1:]]
    for t in threads:
        t.start()
    if todo:
        chunk_function(plant, todo[0])
    for t in threads:
        t.join()


def prefetch(plant: Plant, variants) -> threading.Thread:
    """``prepare`` in a background thread (e.g. while the plan is solved: on a cold cache
    gcc then runs beside the solve); a later ``chunk_function`` waits for it."""
    def run():
        try:
            prepare(plant, list(variants))
        except Exception:  # noqa: BLE001 - e.g. a bad parameter name: the real call says
            pass

    # not a daemon: an interpreter that exits meanwhile (bad input) waits for it rather
    # than stopping it inside CasADi
    thread = threading.Thread(target=run, name="prefetch simulation")
    thread.start()
    return thread


def spectral_radius(plant: Plant, pvals) -> float:
    J = np.array(plant.rest_jacobian()(plant.rest_state(plant.home, pvals), 0.0, pvals))
    return float(np.max(np.abs(np.linalg.eigvals(J)))) or 1.0


def step_grid(grid: np.ndarray, rho: float):
    """(step start times, step sizes, index of the step ending at each grid point)."""
    h = np.diff(grid)
    m = np.maximum(1, np.ceil(h * rho / RHO_STEP - 1e-9)).astype(int)
    first = np.repeat(np.cumsum(m) - m, m)  # index of each step's interval's first step
    starts = np.repeat(grid[:-1], m) + (np.arange(first.size) - first) * np.repeat(h / m, m)
    return starts, np.repeat(h / m, m), np.cumsum(m) - 1


def integrate(fun: ca.Function, x0, pvals, reference, duration, grid, rho):
    """States at every point of ``grid`` (sorted, from 0; the move's end and the
    reference's breakpoints in it): x' = f(x, v, p) with v = reference(t) (vectorised:
    values (T,), or (T, m) for ``fun`` of a plant of m inputs) on [0, duration], 0
    after."""
    starts, hs, ends = step_grid(grid, rho)
    moving = starts < duration - 1e-12 * max(1.0, duration)
    stage_t = starts[None, :] + _C[:, None] * hs[None, :]
    m = fun.size1_in(1) // STAGES
    if m == 1:
        V = np.zeros_like(stage_t)
        if np.any(moving):
            tt = np.clip(stage_t[:, moving], 0.0, duration)
            V[:, moving] = np.asarray(reference(tt.ravel()), float).reshape(tt.shape)
    else:
        V = _stage_vectors(reference, stage_t, moving, duration, m)
    K = len(hs)
    pad = (-K) % CHUNK
    V = np.concatenate([V, np.zeros((V.shape[0], pad))], axis=1)
    H = np.concatenate([hs, np.zeros(pad)])
    p = np.asarray(pvals, float)
    x = np.asarray(x0, float)
    out = np.empty((K + pad, len(x)))
    for k in range(0, K + pad, CHUNK):
        block = np.asarray(fun(x, V[:, k:k + CHUNK], H[None, k:k + CHUNK], p))
        out[k:k + CHUNK] = block.T
        x = block[:, -1]
    states = np.vstack([np.asarray(x0, float)[None, :], out[ends]])
    return states


def _stage_vectors(reference, stage_t, moving, duration, m):
    """The stage values (12 m x steps) of a reference of m inputs, stage i's vector in
    rows i m .. i m + m - 1 (``_chunk_function``); zero where the move is over."""
    V = np.zeros((STAGES * m, stage_t.shape[1]))
    if np.any(moving):
        tt = np.clip(stage_t[:, moving], 0.0, duration)
        vals = np.asarray(reference(tt.ravel()), float).reshape(tt.shape + (m,))
        V[:, moving] = vals.transpose(0, 2, 1).reshape(STAGES * m, -1)
    return V


def output_grid(duration, t_end, dt, breakpoints=()):
    """(grid, output mask): the output times of ``simulate`` (every dt, and the move's
    end) joined with the breakpoints inside the move."""
    n = max(1, int(round(t_end / dt)))
    t_out = np.union1d(np.linspace(0.0, t_end, n + 1), [duration])
    t_out = t_out[t_out <= t_end]
    inner = np.asarray([b for b in breakpoints if 0.0 < b < min(duration, t_end)], float)
    grid = np.union1d(t_out, inner)
    return grid, np.isin(grid, t_out)
