"""A compiled CasADi function evaluated at many points from C, on one or more threads.

CasADi generates, for every function ``f`` it compiles, the C entry point

    int f(const double **arg, double **res, casadi_int *iw, double *w, int mem)

with its work sizes from ``f_work``.  The solver's per-point data are C-ordered arrays
(one row per point, that point's non-zeros contiguous), so point i's input k starts at
``base_k + i * stride_k`` (stride 0 for an input shared by every point, e.g. the runtime
parameters).  A small C loop (``SOURCE``, compiled once and cached like the CasADi
libraries) calls ``f`` for every point with those pointers: it replaced CasADi's mapped
functions for compiled code (10-25 % faster plans, bench/README.md).  It can split the
points into contiguous parts on POSIX threads it starts and joins itself (ctypes
releases the GIL for the whole call).  ``THREADS`` is 1 unless ``ROBUST_TRAJ_THREADS``
sets more: on the 2-vCPU machine measured, two threads made a plan only 2-4 % faster
(its two logical CPUs gave 1.4x on the heaviest call, and starting a thread costs
0.1-0.2 ms), less than the noise of a loaded machine, while a busy service would
oversubscribe its cores.  A call is split when its points on one thread would take
``PARALLEL_MIN_US`` or more (the fastest time per point seen, from single-thread calls)
and each part has ``PARALLEL_MIN`` points.  Every point is computed by the same code
whatever the split, so the results do not depend on it; the generated code of an SX
function is pure, with every work array passed in, so threads share only the inputs.

Measured alternatives (bench/README.md): CasADi's mapped functions evaluated through a
``FunctionBuffer`` hold the GIL (two Python threads gave 1.17x), its "thread" map was
four times slower, and handing half of the points to a Python worker thread cost more
than it saved below a few milliseconds of work.
"""
from __future__ import annotations

import ctypes
import math
import os
import threading
import time

from .codegen import LOAD_LOCK, address, c_library

SOURCE = r"""
#include <pthread.h>
#include <stdlib.h>

typedef long long casadi_int;
typedef int (*casadi_fun)(const double **, double **, casadi_int *, double *, int);

typedef struct {
    casadi_fun f;
    long long first, last;
    int n_in, n_out;
    const long long *in_stride, *out_stride;
    const double **in_base;
    double **out_base;
    long long sz_arg, sz_res, sz_iw, sz_w;
    int flag;
} job_t;

/* f at points [first, last): input k of point i at in_base[k] + i * in_stride[k] */
static void *run(void *p) {
    job_t *j = (job_t *)p;
    const double **arg = malloc(sizeof(double *) * (j->sz_arg > j->n_in ? j->sz_arg : j->n_in));
    double **res = malloc(sizeof(double *) * (j->sz_res > j->n_out ? j->sz_res : j->n_out));
    casadi_int *iw = malloc(sizeof(casadi_int) * (j->sz_iw > 0 ? j->sz_iw : 1));
    double *w = malloc(sizeof(double) * (j->sz_w > 0 ? j->sz_w : 1));
    j->flag = (arg && res && iw && w) ? 0 : -1;
    for (long long i = j->first; i < j->last && !j->flag; ++i) {
        for (int k = 0; k < j->n_in; ++k) arg[k] = j->in_base[k] + i * j->in_stride[k];
        for (int k = 0; k < j->n_out; ++k) res[k] = j->out_base[k] + i * j->out_stride[k];
        j->flag = j->f(arg, res, iw, w, 0);
    }
    free(arg); free(res); free(iw); free(w);
    return 0;
}

/* points [0, n) in `threads` contiguous parts, the first in the calling thread */
int rt_map(void *fp, long long n, int threads, int n_in, const long long *in_stride,
           const double **in_base, int n_out, const long long *out_stride,
           double **out_base, const long long *sizes) {
    job_t jobs[8];
    pthread_t tid[8];
    int started[8] = {0};
    if (threads < 1) threads = 1;
    if (threads > 8) threads = 8;
    for (int t = 0; t < threads; ++t) {
        job_t j = {(casadi_fun)fp, n * t / threads, n * (t + 1) / threads, n_in, n_out,
                   in_stride, out_stride, in_base, out_base,
                   sizes[0], sizes[1], sizes[2], sizes[3], 0};
        jobs[t] = j;
    }
    for (int t = 1; t < threads; ++t)
        started[t] = pthread_create(&tid[t], 0, run, &jobs[t]) == 0;
    run(&jobs[0]);
    int flag = jobs[0].flag;
    for (int t = 1; t < threads; ++t) {
        if (started[t]) pthread_join(tid[t], 0);
        else run(&jobs[t]);  /* no thread could be started: done here */
        if (jobs[t].flag) flag = jobs[t].flag;
    }
    return flag;
}
"""
FLAGS = ("-O2", "-fPIC", "-shared", "-pthread")
PARALLEL_MIN = 64  # points per thread at least
# a call is split only when it is expected to take this long on one thread (us): starting
# and joining a thread costs 0.1-0.2 ms on the 2-core VM measured, and its two logical
# CPUs gave 1.4x on the crane's Jacobian blocks (bench/README.md)
PARALLEL_MIN_US = 1500.0


def _default_threads() -> int:
    env = os.environ.get("ROBUST_TRAJ_THREADS", "").strip()
    try:
        return max(1, min(8, int(env))) if env else 1
    except ValueError:
        return 1


THREADS = _default_threads()

_lock = threading.Lock()
_driver = None
_driver_info: dict = {}
_libraries: dict = {}


def driver():
    """The compiled loop (ctypes), or None when it cannot be built (``driver_info``)."""
    global _driver
    with _lock:
        if _driver is None and not _driver_info:
            p, i, n = ctypes.c_void_p, ctypes.c_int, ctypes.c_longlong
            _driver, info = c_library(SOURCE, "rt_map", FLAGS, ("rt_map",), {
                "rt_map": ([p, n, i, i, p, p, i, p, p, p], i)})
            _driver_info.update(info)
        return _driver


def driver_info() -> dict:
    driver()
    return dict(_driver_info)


def _library(path: str):
    with _lock:
        lib = _libraries.get(path)
        if lib is None:
            with LOAD_LOCK:
                lib = _libraries[path] = ctypes.CDLL(path)
        return lib


class CompiledMap:
    """Function ``name`` of the compiled library at ``path``, evaluated over points;
    ``shared[k]`` marks input k as the same for every point."""

    def __init__(self, path: str, name: str, shared):
        self._drv = driver()
        if self._drv is None:
            raise RuntimeError("the evaluation loop cannot be built: "
                               + _driver_info.get("reason", "unknown reason"))
        lib = _library(path)
        self._fp = ctypes.cast(getattr(lib, name), ctypes.c_void_p).value
        work = getattr(lib, f"{name}_work")
        work.argtypes = [ctypes.c_void_p] * 4
        work.restype = ctypes.c_int
        sizes = [ctypes.c_longlong() for _ in range(4)]
        if work(*[ctypes.byref(s) for s in sizes]) != 0:
            raise RuntimeError(f"{name}_work failed")
        self._sizes = (ctypes.c_longlong * 4)(*[s.value for s in sizes])  # arg res iw w
        self._shared = list(shared)
        self._us_per_point = None  # fastest single-thread time per point seen

    def _threads(self, n, threads):
        threads = THREADS if threads is None else max(1, int(threads))
        threads = max(1, min(threads, n // PARALLEL_MIN))
        if threads > 1 and (self._us_per_point is None
                            or self._us_per_point * n < PARALLEL_MIN_US):
            threads = 1
        return threads

    def __call__(self, args, outs, n: int, threads: int | None = None):
        """Evaluate at n points: ``args`` C-ordered float arrays (n rows, or shared),
        ``outs`` C-ordered (n, ...) float arrays, written in place; on ``threads``
        (default ``THREADS``), each with at least ``PARALLEL_MIN`` points."""
        threads = self._threads(n, threads)
        n_in, n_out = len(args), len(outs)
        # plain ctypes arrays: numpy's per-array helpers (np.prod, np.array) cost more
        # than the evaluation of a small mesh (bench/README.md, the evaluation loop)
        in_stride = (ctypes.c_longlong * n_in)(*[
            0 if sh else math.prod(a.shape[1:]) for a, sh in zip(args, self._shared)])
        out_stride = (ctypes.c_longlong * n_out)(*[math.prod(o.shape[1:]) for o in outs])
        in_base = (ctypes.c_void_p * n_in)(*[address(a) for a in args])
        out_base = (ctypes.c_void_p * n_out)(*[address(o) for o in outs])
        t0 = time.perf_counter()
        flag = self._drv.rt_map(self._fp, n, threads, n_in, in_stride, in_base, n_out,
                                out_stride, out_base, self._sizes)
        if threads == 1 and n >= PARALLEL_MIN:
            us = 1e6 * (time.perf_counter() - t0) / n
            if self._us_per_point is None or us < self._us_per_point:
                self._us_per_point = us
        if flag:
            raise RuntimeError(f"evaluation failed with flag {flag}")
