"""Compile CasADi functions to C, cached on disk.

The C source that CasADi generates for a set of functions is hashed together with the
CasADi version, the compiler and its flags; the shared library is kept under
``$ROBUST_TRAJ_CACHE`` (default ``~/.cache/robust_traj``) and reused by every later
process.  Without a C compiler, or when compiling fails, the original (interpreted)
functions are returned and ``info["compiled"]`` is False.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

FLAGS = ("-O1", "-fPIC", "-shared")


def cache_dir() -> Path:
    root = os.environ.get("ROBUST_TRAJ_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "robust_traj")
    return Path(root)


def find_compiler() -> str | None:
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def compile_functions(functions: list[ca.Function], stem: str, enabled: bool = True):
    """Return (functions, info): compiled equivalents of ``functions`` where possible."""
    info = {"compiled": False, "library": None, "compile_time_s": 0.0, "cached": False}
    compiler = find_compiler() if enabled else None
    if compiler is None:
        info["reason"] = "disabled" if not enabled else "no C compiler found"
        return list(functions), info
    gen = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
    for f in functions:
        gen.add(f)
    source = gen.dump()
    key = hashlib.sha256("\n".join([source, ca.__version__, compiler, *FLAGS]).encode())
    lib = cache_dir() / f"{stem}_{key.hexdigest()[:20]}.so"
    if lib.exists():
        info["cached"] = True
    else:
        import time
        t0 = time.perf_counter()
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            src = Path(tmp) / f"{stem}.c"
            src.write_text(source)
            out = Path(tmp) / lib.name
            proc = subprocess.run([compiler, *FLAGS, "-o", str(out), str(src), "-lm"],
                                  capture_output=True, text=True)
            if proc.returncode != 0:
                info["reason"] = "compiler failed: " + proc.stderr[-500:]
                return list(functions), info
            os.replace(out, lib)  # atomic: concurrent processes never see half a file
        info["compile_time_s"] = time.perf_counter() - t0
    try:
        compiled = [ca.external(f.name(), str(lib)) for f in functions]
    except RuntimeError as exc:  # a stale or broken library: fall back, never fail
        info["reason"] = f"loading {lib} failed: {exc}"
        return list(functions), info
    info.update(compiled=True, library=str(lib))
    return compiled, info
