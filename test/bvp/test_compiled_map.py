"""The C loop over points (native/compiled_map.py) against CasADi's own mapped
evaluation of the same compiled functions: the same numbers, bit for bit, on one thread
and split between two, for every function the solver evaluates."""
import numpy as np
import pytest

from robust_traj.models import Crane
from robust_traj.native import compiled_map

PARAMS = {"L1": 0.47, "L2": 0.391, "m1": 0.192, "m2": 0.203, "g": 9.81, "tau": 0.002}


def _inputs(solver, ocp, kind, n, rng, P):
    """Random per-point inputs of ``kind`` (n points) and its shared ones, with the
    output shapes ``_call`` gives it."""
    m, nnz = ocp.m, solver.jac_sparsity.nnz()
    Y = rng.normal(scale=0.1, size=(n + 1, m))
    F = rng.normal(size=(n + 1, m))
    J = rng.normal(size=(n + 1, nnz))
    h = rng.uniform(1e-3, 1e-2, n)
    scale = 1.0 + rng.uniform(size=m)
    table = {
        "node": ([Y[:n], P], [(n, m), (n, nnz)]),
        "colloc": ([Y[:-1], Y[1:], F[:-1], F[1:], J[:-1], J[1:], h, P],
                   [(n, m), (n, 2 * m, m)]),
        "approx": ([J[:-1], J[1:], h], [(n, 2 * m, m)]),
        "resid": ([Y[:-1], Y[1:], F[:-1], F[1:], h, P], [(n, m)]),
        "error": ([Y[:-1], Y[1:], F[:-1], F[1:], F[:-1] * 2, F[1:] * 2, h, P, scale],
                  [(n,)]),
        "rhs": ([Y[:n], P], [(n, m)]),
        "rhs2": ([Y[:n], P], [(n, m), (n, m)]),
        "pointwise": ([Y[:n], P], [(n, 4)]),
    }
    return table[kind]


@pytest.mark.parametrize("threads", [1, 2])
def test_the_c_loop_gives_what_casadi_maps_give(planner, monkeypatch, threads):
    if compiled_map.driver() is None:
        pytest.skip("no C compiler: " + compiled_map.driver_info().get("reason", ""))
    monkeypatch.setattr(compiled_map, "PARALLEL_MIN_US", 0.0)  # split whenever allowed
    plant = Crane()
    prob = planner.problem(plant, ("L1",), True)
    # with an empty cache the session's planner answers interpreted while gcc compiles
    assert prob.wait_compiled(timeout=600), "the compile did not end"
    solver, ocp = prob.solver, prob.ocp
    assert solver.codegen.get("compiled"), solver.codegen
    P = ocp.runtime_vector(plant.parameter_vector(PARAMS), 2.8, 0.0, 500.0, 1e-9, 0.5, 1.0)
    rng = np.random.default_rng(7)
    kinds = sorted(solver._base)
    assert {"node", "colloc", "approx", "resid", "error", "rhs", "rhs2"} <= set(kinds)
    for kind in kinds:
        fast = solver._compiled_map(kind)
        assert fast is not None, kind
        for n in (3, 2 * compiled_map.PARALLEL_MIN + 1, 517):
            args, shapes = _inputs(solver, ocp, kind, n, rng, P)
            args = [np.ascontiguousarray(a, dtype=float) for a in args]
            outs = [np.full(s, np.nan) for s in shapes]
            fast(args, outs, n, threads)
            maps = dict(solver._compiled_maps)
            try:
                solver._compiled_maps = {k: None for k in solver._base}  # CasADi's maps
                ref = solver._call(kind, n, args, shapes)
            finally:
                solver._compiled_maps = maps
            for o, r in zip(outs, ref):
                assert np.array_equal(o, r), (kind, n, threads)


def test_interpreted_functions_keep_casadi_maps():
    """Without compiled functions (``compile=False``) there is no library to loop over:
    the solver evaluates CasADi's maps, with the same plan as the compiled one."""
    from robust_traj.planning.planner import Planner
    pl = Planner(compile=False)
    prob = pl.problem(Crane(), ("L1",))
    assert all(prob.solver._compiled_map(k) is None for k in prob.solver._base)


def test_cpu_specific_code_gives_the_portable_results_bit_for_bit(tmp_path, monkeypatch):
    """CasADi's code is compiled with ``-march=native -ffp-contract=off``: the bounded
    joint's solver functions give, on random inputs, exactly what the portable ``-O1``
    build of the same source gives (the gain is the CPU's instruction encodings, not a
    change of arithmetic: GCC 12 at -O1 forms no fused multiply-adds either way, and the
    flag keeps it so where a compiler would); a compiler that refuses the flags gets the
    portable ones (a flag no compiler knows stands in for it)."""
    import casadi as ca

    from robust_traj.models import Joint
    from robust_traj.native import codegen
    from robust_traj.planning.planner import Planner

    flags = codegen.casadi_flags()
    if codegen.find_compiler() is None or flags == codegen.FLAGS:
        pytest.skip("no compiler taking -march=native here")
    assert set(codegen.NATIVE) <= set(flags)
    monkeypatch.setenv("ROBUST_TRAJ_CACHE", str(tmp_path))
    prob = Planner(compile=False).problem(Joint(), ("k",), True)
    solver, ocp = prob.solver, prob.ocp
    kinds = ("node", "colloc", "resid", "approx", "error", "rhs2")
    gen = ca.CodeGenerator("joint_flags.c", {"with_header": False})
    for kind in kinds:
        gen.add(solver._base[kind])
    source = gen.dump()
    libs = [codegen.build_library(source, "joint_flags", f)[0]
            for f in (flags, codegen.FLAGS)]
    assert all(libs) and libs[0] != libs[1]
    rng = np.random.default_rng(3)
    P = ocp.runtime_vector(Joint().parameter_vector(), 3.75, 0.0, 500.0, 1e-9, 2.5, 1.0)
    for kind in kinds:
        ins, _ = _inputs(solver, ocp, kind, 4, rng, P)
        for point in range(4):  # each input of one point (the shared ones whole)
            base = solver._base[kind]
            args = []
            for k, a in enumerate(ins):
                a = a[point] if k < solver._first_shared.get(kind, 1) else a
                sp = base.sparsity_in(k)  # J: its non-zeros in the sparsity's order
                args.append(ca.DM(sp, np.ravel(a)) if sp.nnz() == np.size(a) else a)
            outs = [ca.external(base.name(), str(lib))(*args) for lib in libs]
            outs = [o if isinstance(o, (list, tuple)) else [o] for o in outs]
            for a, b in zip(*outs):
                a, b = np.array(a), np.array(b)
                assert np.isfinite(a).mean() > 0.9, kind
                assert np.array_equal(a, b, equal_nan=True), kind
    monkeypatch.setattr(codegen, "NATIVE", ("-march=no-such-cpu-anywhere",))
    monkeypatch.setattr(codegen, "_native", {})
    assert codegen.casadi_flags() == codegen.FLAGS
