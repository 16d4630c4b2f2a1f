"""Compile C to shared libraries, cached on disk.

The C source (for CasADi functions: the code CasADi generates for them) is hashed together
with the compiler, its flags and any further key (the CasADi version); the shared library
is kept under ``$ROBUST_TRAJ_CACHE`` (default ``~/.cache/robust_traj``) and reused by every
later process.  Without a C compiler, or when compiling fails, ``compile_functions``
returns the original (interpreted) functions with ``info["compiled"]`` False, and
``build_library`` returns no library.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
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


def build_library(source: str, stem: str, flags=FLAGS, key=(), enabled: bool = True):
    """Return (path or None, info): ``source`` compiled to ``<cache>/<stem>_<hash>.so``,
    or the cached library of an earlier compilation of the same source, compiler, flags
    and ``key``."""
    info = {"compiled": False, "library": None, "compile_time_s": 0.0, "cached": False}
    compiler = find_compiler() if enabled else None
    if compiler is None:
        info["reason"] = "disabled" if not enabled else "no C compiler found"
        return None, info
    digest = hashlib.sha256("\n".join([source, *key, compiler, *flags]).encode())
    lib = cache_dir() / f"{stem}_{digest.hexdigest()[:20]}.so"
    if lib.exists():
        info["cached"] = True
    else:
        t0 = time.perf_counter()
        try:
            lib.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
                src = Path(tmp) / f"{stem}.c"
                src.write_text(source)
                out = Path(tmp) / lib.name
                proc = subprocess.run([compiler, *flags, "-o", str(out), str(src), "-lm"],
                                      capture_output=True, text=True)
                if proc.returncode != 0:
                    info["reason"] = "compiler failed: " + proc.stderr[-500:]
                    return None, info
                os.replace(out, lib)  # atomic: concurrent processes never see half a file
        except OSError as exc:  # e.g. a read-only cache directory
            info["reason"] = f"cannot write the library: {exc}"
            return None, info
        info["compile_time_s"] = time.perf_counter() - t0
    info.update(compiled=True, library=str(lib))
    return lib, info


def compile_functions(functions: list[ca.Function], stem: str, enabled: bool = True):
    """Return (functions, info): compiled equivalents of ``functions`` where possible."""
    if not enabled or find_compiler() is None:  # do not generate code that is not used
        return list(functions), build_library("", stem, enabled=enabled)[1]
    gen = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
    for f in functions:
        gen.add(f)
    lib, info = build_library(gen.dump(), stem, FLAGS, key=(ca.__version__,),
                              enabled=enabled)
    if lib is None:
        return list(functions), info
    try:
        compiled = [ca.external(f.name(), str(lib)) for f in functions]
    except RuntimeError as exc:  # a stale or broken library: fall back, never fail
        info.update(compiled=False, reason=f"loading {lib} failed: {exc}")
        return list(functions), info
    return compiled, info
