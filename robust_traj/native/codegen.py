"""Compile C to shared libraries, cached on disk.

The C source (for CasADi functions: the code CasADi generates for them) is hashed together
with the compiler, its flags and any further key (the CasADi version); the shared library
is kept under ``$ROBUST_TRAJ_CACHE`` (default ``~/.cache/robust_traj``) and reused by every
later process.  Without a C compiler, or when compiling fails, ``compile_functions``
returns the original (interpreted) functions with ``info["compiled"]`` False, and
``build_library`` returns no library.
"""
from __future__ import annotations

import ctypes
import hashlib
import json
import os
import platform
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import casadi as ca

FLAGS = ("-O1", "-fPIC", "-shared")
# CasADi's code is compiled for this CPU when the compiler takes these flags
# (``casadi_flags``): 1.13-1.18x faster functions at the same compile time (crane,
# bench/README.md; the CPU's instruction encodings: GCC 12 at -O1 forms no fused
# multiply-adds, and ``-ffp-contract=off`` keeps every operation and its rounding those
# of the portable build with any compiler; test_compiled_map.py checks it bit for bit).
NATIVE = ("-march=native", "-ffp-contract=off")
_native: dict = {}
# Compiles run from threads (background compiles, parallel ones) while other threads load
# libraries: CPython's vfork child can leave the dynamic loader's lock taken in the
# parent (a request thread then hangs in dlopen; seen here), so children are forked.
if hasattr(subprocess, "_USE_VFORK"):
    subprocess._USE_VFORK = False
LOAD_LOCK = threading.Lock()  # one dlopen of ours at a time


def _external(name: str, lib) -> ca.Function:
    with LOAD_LOCK:
        return ca.external(name, str(lib))
LOCK_AGE = 300.0  # s: an older lock is a compile that died


def cache_dir() -> Path:
    root = os.environ.get("ROBUST_TRAJ_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "robust_traj")
    return Path(root)


def find_compiler() -> str | None:
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def casadi_flags() -> tuple:
    """The flags CasADi's generated code is compiled with: ``FLAGS``, with ``NATIVE``
    and the CPU (``cpu_key``, which then joins every key the flags are hashed into) when
    the compiler accepts them (probed once per process, about 20 ms)."""
    compiler = find_compiler()
    if compiler not in _native:
        ok = False
        if compiler is not None:
            try:
                ok = subprocess.run([compiler, *NATIVE, "-fsyntax-only", "-x", "c",
                                     os.devnull], capture_output=True,
                                    timeout=30).returncode == 0
            except (OSError, subprocess.SubprocessError):
                ok = False
        _native[compiler] = FLAGS + NATIVE + (f"-DRT_CPU={cpu_key()}",) if ok else FLAGS
    return _native[compiler]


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


def cpu_key() -> str:
    """A digest of this CPU's model and instruction-set flags (Linux ``/proc/cpuinfo``;
    else the platform's processor name): the cache key of code compiled with
    ``-march=native``, so that a cache shared between machines never hands one
    another's instructions."""
    text = ""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith(("model name", "flags", "Features", "CPU part")):
                    text += line
                if not line.strip() and text:  # the first processor's block is enough
                    break
    except OSError:
        pass
    text = text or platform.machine() + platform.processor()
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def address(a) -> int:
    """The address of a C-contiguous numpy array's first element, for a C call: through
    the buffer protocol, about three times faster than ``a.ctypes.data`` (a call on a
    small mesh feels the difference), which remains for read-only arrays (the buffer
    protocol exports only writable ones here)."""
    try:
        return ctypes.addressof(ctypes.c_char.from_buffer(a))
    except (TypeError, ValueError, BufferError):
        return a.ctypes.data


def c_library(source: str, stem: str, flags, key, signatures: dict):
    """(ctypes library or None, info): hand-written C ``source`` compiled and cached
    (``build_library``), loaded under ``LOAD_LOCK``, each function of ``signatures``
    (name: (argtypes, restype)) declared."""
    path, info = build_library(source, stem, flags, key=key)
    if path is None:
        return None, info
    try:
        with LOAD_LOCK:
            lib = ctypes.CDLL(str(path))
    except OSError as exc:
        info.update(compiled=False, reason=f"loading {path} failed: {exc}")
        return None, info
    for name, (argtypes, restype) in signatures.items():
        fun = getattr(lib, name)
        fun.argtypes, fun.restype = argtypes, restype
    return lib, info


def compile_functions(functions: list[ca.Function], stem: str, enabled: bool = True):
    """Return (functions, info): compiled equivalents of ``functions`` where possible."""
    if not enabled or find_compiler() is None:  # do not generate code that is not used
        return list(functions), build_library("", stem, enabled=enabled)[1]
    gen = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
    for f in functions:
        gen.add(f)
    lib, info = build_library(gen.dump(), stem, casadi_flags(), key=(ca.__version__,),
                              enabled=enabled)
    if lib is None:
        return list(functions), info
    try:
        compiled = [_external(f.name(), lib) for f in functions]
    except RuntimeError as exc:  # a stale or broken library: fall back, never fail
        info.update(compiled=False, reason=f"loading {lib} failed: {exc}")
        return list(functions), info
    return compiled, info


# ---------------------------------------------------------------- keyed libraries
# A library named by the inputs of a build (``key``: e.g. a digest of the serialised
# CasADi functions a problem's solver functions are built from) rather than by the
# generated code: a later process finds it, with the manifest beside it (the function
# names and the caller's ``meta``), without building or generating anything.

def keyed_paths(stem: str, key: str):
    """(library, manifest) paths of ``key`` for the current compiler, flags and CasADi."""
    compiler = find_compiler() or "none"
    digest = hashlib.sha256("\n".join([key, ca.__version__, compiler, *casadi_flags()])
                            .encode())
    base = cache_dir() / f"{stem}_k{digest.hexdigest()[:20]}"
    return base.with_suffix(".so"), base.with_suffix(".json")


def load_keyed(stem: str, key: str, enabled: bool = True):
    """(compiled functions, meta, info) of an earlier ``compile_keyed``, or None."""
    if not enabled or find_compiler() is None:
        return None
    lib, manifest = keyed_paths(stem, key)
    if not (lib.exists() and manifest.exists()):
        return None
    try:
        data = json.loads(manifest.read_text())
        funcs = [_external(name, lib) for name in data["functions"]]
    except (OSError, ValueError, KeyError, RuntimeError):
        return None  # a broken or half-written entry: built again
    info = {"compiled": True, "library": str(lib), "compile_time_s": 0.0, "cached": True}
    return funcs, data.get("meta", {}), info


def _prepare(functions, stem, meta, compiler, lib: Path, manifest: Path):
    """Write the manifest of ``lib``; then link the library an earlier version compiled
    from the same code (named by its source) under the key and load it, else write the C
    source to compile.  (loaded functions, None) or (None, the source's path); OSError
    when the cache cannot be written."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    gen = ca.CodeGenerator(f"{stem}.c", {"with_header": False})
    for f in functions:
        gen.add(f)
    source = gen.dump()
    tmp = manifest.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"functions": [f.name() for f in functions],
                               "meta": meta or {}}))
    os.replace(tmp, manifest)
    legacy = hashlib.sha256("\n".join([source, ca.__version__, compiler, *casadi_flags()])
                            .encode()).hexdigest()[:20]
    legacy = cache_dir() / f"{stem}_{legacy}.so"
    if legacy.exists():
        link = lib.with_suffix(f".{os.getpid()}.link")
        os.link(legacy, link)
        os.replace(link, lib)
        try:
            return [_external(f.name(), lib) for f in functions], None
        except RuntimeError:
            pass
    src = lib.with_suffix(f".{os.getpid()}.{threading.get_ident()}.c")
    src.write_text(source)
    return None, src


def compile_keyed(functions: list[ca.Function], stem: str, key: str, meta=None,
                  enabled: bool = True, background: bool = False, on_done=None):
    """Compile ``functions`` to the library of ``key`` (its manifest written first, the
    library renamed into place when complete).  In the foreground returns (compiled or
    the original functions, info).  With ``background`` returns (the original functions,
    info with ``compiling`` True) at once: gcc runs as a detached process (it finishes,
    and the next process finds the library, even when this one exits first) and, when it
    ends, ``on_done(compiled functions or None, info)`` is called from a thread."""
    compiler = find_compiler() if enabled else None
    info = {"compiled": False, "library": None, "compile_time_s": 0.0, "cached": False}
    if compiler is None:
        info["reason"] = "disabled" if not enabled else "no C compiler found"
        return list(functions), info
    lib, manifest = keyed_paths(stem, key)
    try:
        compiled, src = _prepare(functions, stem, meta, compiler, lib, manifest)
    except OSError as exc:
        info["reason"] = f"cannot write the library: {exc}"
        return list(functions), info
    if compiled is not None:
        info.update(compiled=True, library=str(lib), cached=True)
        return compiled, info
    out = src.with_suffix(".so")
    # one compile per library on the machine: a process that finds another's lock (less
    # than LOCK_AGE s old) does not start a second one and keeps the interpreted functions
    lock = lib.with_suffix(".lock")
    try:
        if background and lock.exists() and time.time() - lock.stat().st_mtime < LOCK_AGE:
            src.unlink(missing_ok=True)
            threading.Thread(target=_await_other, args=(functions, lib, lock, info,
                                                        on_done),
                             name=f"await {stem}", daemon=True).start()
            return list(functions), dict(info, compiling=True,
                                         reason="compiled by another process")
        lock.touch()
    except OSError:
        pass
    script = (f'"$0" {" ".join(casadi_flags())} -o "$1" "$2" -lm && mv -f "$1" "$3"; '
              f'status=$?; rm -f "$2" "$1" "$4"; exit $status')
    t0 = time.perf_counter()
    proc = subprocess.Popen(["sh", "-c", script, compiler, str(out), str(src), str(lib),
                             str(lock)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=background)

    def finish():
        _, err = proc.communicate()
        done = dict(info, compile_time_s=time.perf_counter() - t0)
        if proc.returncode != 0 or not lib.exists():
            done["reason"] = "compiler failed: " + (err or "")[-500:]
            return None, done
        try:
            compiled = [_external(f.name(), lib) for f in functions]
        except RuntimeError as exc:
            done["reason"] = f"loading {lib} failed: {exc}"
            return None, done
        done.update(compiled=True, library=str(lib))
        return compiled, done

    if not background:
        compiled, done = finish()
        return (compiled or list(functions)), done

    def run():
        compiled, done = finish()
        if on_done is not None:
            on_done(compiled, done)

    threading.Thread(target=run, name=f"compile {stem}", daemon=True).start()
    return list(functions), dict(info, compiling=True,
                                 reason="compiling in the background")


def _await_other(functions, lib: Path, lock: Path, info: dict, on_done):
    """Another process compiles ``lib``: wait (polling) until it is there or the lock is
    gone, then hand over the loaded functions (None when it never came)."""
    t0 = time.perf_counter()
    while not lib.exists() and lock.exists() and time.perf_counter() - t0 < LOCK_AGE:
        time.sleep(0.5)
    done = dict(info, compile_time_s=time.perf_counter() - t0)
    compiled = None
    if lib.exists():
        try:
            compiled = [_external(f.name(), lib) for f in functions]
            done.update(compiled=True, library=str(lib), cached=True)
        except RuntimeError as exc:
            done["reason"] = f"loading {lib} failed: {exc}"
    else:
        done["reason"] = "the other process's compile did not finish"
    if on_done is not None:
        on_done(compiled, done)
