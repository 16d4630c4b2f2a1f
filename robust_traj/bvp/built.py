"""A problem's solver functions, built once per machine: loaded from the cache without
rebuilding the CasADi expressions, or built and compiled (in the background while the
interpreted functions answer).

The cache key is a digest of what the functions are built from: the serialised CasADi
right-hand side and pointwise functions of the optimal control problem (cheap to build,
about 30 ms for the robust crane), their sizes, the scheme and the source of
``collocation.py`` (which builds them); ``codegen.keyed_paths`` adds the CasADi version,
the compiler and its flags.  A hit loads the compiled library directly (no symbolic
build, no code generation: the 0.9 s of building and CSE and the code generation of a
cold process are skipped).  A miss builds the functions; with ``background`` the problem
answers with them interpreted (CasADi's virtual machine: slower, the same functions)
while gcc compiles the library, and switches to the compiled ones when it is loaded; a
failed compile keeps the interpreted ones (``solver.codegen["reason"]``).
"""
from __future__ import annotations

import hashlib
import threading
from pathlib import Path

from . import collocation
from ..native.codegen import compile_keyed, load_keyed
from .collocation import build_functions
from .solver import CollocationSolver

_SOURCE = hashlib.sha256(Path(collocation.__file__).read_bytes()).hexdigest()


def build_key(ocp, scheme: str) -> str:
    h = hashlib.sha256()
    for part in (ocp.rhs.serialize(), ocp.pointwise.serialize(),
                 f"{ocp.m} {ocp.P.shape[0]} {scheme}", _SOURCE):
        h.update(part.encode())
    return h.hexdigest()


class SolverFunctions:
    """The solver of one problem: ``current`` is the compiled solver once it is ready,
    the interpreted one before (``compiled`` is set when the switch happened or the
    compile failed)."""

    def __init__(self, ocp, name: str, compile: bool, scheme: str, background: bool):
        self.compiled = threading.Event()
        self._solver = None
        extra = {"pointwise": ocp.pointwise}
        n_params = ocp.P.shape[0]
        stem = f"{name}_{scheme.replace('-', '')}"
        key = build_key(ocp, scheme)

        def make(functions):
            return CollocationSolver(ocp.rhs, ocp.m, n_params, name, compile=compile,
                                     extra=extra, scheme=scheme, functions=functions)

        hit = load_keyed(stem, key, enabled=compile)
        if hit is not None:
            funcs, meta, info = hit
            kinds = meta["kinds"]
            sparsity = funcs[kinds.index("node")].sparsity_out(1)
            self._solver = make((funcs, kinds, sparsity, info))
            self.compiled.set()
            return
        funcs, kinds, sparsity = build_functions(ocp.rhs, ocp.m, n_params, name, scheme,
                                                 extra)
        ready = threading.Event()  # the interpreted solver is in place

        def done(compiled, info):
            ready.wait()
            if compiled is not None:
                self._solver = make((compiled, kinds, sparsity, info))
            else:
                self._solver.codegen = info  # keeps the interpreted functions
            self.compiled.set()

        funcs, info = compile_keyed(funcs, stem, key, {"kinds": kinds}, enabled=compile,
                                    background=background, on_done=done)
        self._solver = make((funcs, kinds, sparsity, info))
        ready.set()
        if not info.get("compiling"):
            self.compiled.set()

    @property
    def current(self) -> CollocationSolver:
        return self._solver
