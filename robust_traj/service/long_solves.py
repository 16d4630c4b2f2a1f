"""Long solves (range plans) in a worker process, so that they do not hold up the
planner's ordinary requests: Python's GIL lets one thread compute at a time, and a
range plan linearises and discretises 41 to 81 plants and solves QPs on all of them
(0.07 s for the crane's L1 +-20 %, 0.34 s with ``u_max`` and its bound checked first).

``LongSolves`` starts one worker process (multiprocessing's ``spawn`` context: a
``fork`` of a process that has initialised ROS does not work) that lowers its own
priority (``os.nice(WORKER_NICE)``), so on a loaded machine the node's own requests get
the cores first.  The worker plans one request at a time with ``motion.plan_motion`` (a
``Planner`` of its own) and sends back an ``answer.Answer``.  ``run`` blocks the calling
thread until the answer comes; at most ``limit`` requests are in the worker at once (the
one solving and those waiting): beyond that ``run`` answers at once with a refusal that
names the limit (status BUSY: ask again), instead of queueing without end.  If the worker
dies, the requests in it are answered with a refusal saying so (INTERNAL_ERROR) and the
next request starts a new worker.  ``stop`` ends the worker (asked, then terminated) and
answers what was waiting (BUSY).  No ROS.
"""
from __future__ import annotations

import itertools
import os
import queue
import signal
import threading

from ..status import BUSY, INTERNAL_ERROR
from .answer import Answer

WORKER_NICE = 10   # added to the worker's niceness
STOP_WAIT = 1.0    # s the worker gets to leave on its own at stop
_BLOCKED = {signal.SIGINT, signal.SIGTERM}


def _die_with_parent():
    """Linux: SIGTERM to this process when its parent dies (a killed node leaves no
    orphaned solve behind)."""
    try:
        import ctypes
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001 - not Linux: the parent's stop ends it
        pass


def _worker(jobs, results, scenario_files, nice):
    """The worker process: plan each job until ``None``.  It starts with SIGINT and
    SIGTERM blocked (``LongSolves._start``); SIGINT stays ignored (a Ctrl-C reaches the
    node's whole process group: the node stops the worker), SIGTERM ends it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _BLOCKED)
    _die_with_parent()
    if nice:
        os.nice(nice)
    from ..models.scenarios import builtin_names, load_scenario
    from ..planning.planner import Planner
    from .answer import answer_of
    from .motion import plan_motion
    scenarios = {n: load_scenario(n) for n in builtin_names()}
    for path in scenario_files:
        sc = load_scenario(path)
        scenarios[sc.name] = sc
    planner = Planner()
    while True:
        job = jobs.get()
        if job is None:
            return
        job_id, req, kwargs = job
        try:
            out = answer_of(plan_motion(planner, req, scenarios, **kwargs))
        except Exception as exc:  # noqa: BLE001 - a request must never kill the worker
            out = Answer(False, f"internal error in the long-solve worker: {exc!r}",
                         status=INTERNAL_ERROR)
        results.put((job_id, out))


class LongSolves:
    """A worker process for long solves with at most ``limit`` requests in it (module
    docstring).  ``scenario_files``: the node's extra scenarios, loaded by the worker."""

    def __init__(self, limit: int, scenario_files=(), nice: int = WORKER_NICE):
        import multiprocessing
        self.limit = int(limit)
        self._ctx = multiprocessing.get_context("spawn")
        self._files, self._nice = [str(f) for f in scenario_files if f], int(nice)
        self._lock = threading.Lock()
        self._pending = {}  # job id -> [threading.Event, Answer | None]
        self._ids = itertools.count(1)
        self._stopping = False
        self._proc = None
        self._start()

    def _start(self):
        """A new worker and the thread that reads its answers (under ``_lock``)."""
        self._jobs, self._results = self._ctx.Queue(), self._ctx.Queue()
        self._proc = self._ctx.Process(target=_worker, name="long-solves", daemon=True,
                                       args=(self._jobs, self._results, self._files,
                                             self._nice))
        # blocked while it starts (inherited through the spawn's exec): a Ctrl-C during
        # its imports must not kill it with a traceback
        old = signal.pthread_sigmask(signal.SIG_BLOCK, _BLOCKED)
        try:
            self._proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        threading.Thread(target=self._read, args=(self._proc, self._results),
                         name="long-solves-answers", daemon=True).start()

    def _read(self, proc, results):
        while True:
            try:
                job_id, out = results.get(timeout=0.5)
            except queue.Empty:
                if proc.is_alive():
                    continue
                self._fail_all(proc, f"the long-solve worker stopped (exit code "
                                     f"{proc.exitcode}) before answering", INTERNAL_ERROR)
                return
            except (EOFError, OSError):
                self._fail_all(proc, "the long-solve worker's pipe closed", INTERNAL_ERROR)
                return
            self._answer(job_id, out)

    def _answer(self, job_id, out):
        with self._lock:
            slot = self._pending.pop(job_id, None)
        if slot is not None:
            slot[1] = out
            slot[0].set()

    def _fail_all(self, proc, why, status=BUSY):
        with self._lock:
            if proc is not self._proc:
                return
            slots, self._pending = list(self._pending.values()), {}
            self._proc = None
        for slot in slots:
            slot[1] = Answer(False, why, status=status)
            slot[0].set()

    @property
    def pid(self):
        """The worker's process id (None when none runs)."""
        proc = self._proc
        return None if proc is None else proc.pid

    @property
    def in_flight(self) -> int:
        """Requests in the worker now (solving or waiting)."""
        with self._lock:
            return len(self._pending)

    def run(self, req, on_queued=None, **kwargs) -> Answer:
        """``plan_motion(planner, req, scenarios, **kwargs)`` in the worker, its answer;
        a refusal at once when ``limit`` requests are in it already.  ``on_queued(n)`` is
        called once the request is in, with the number of requests in the worker."""
        with self._lock:
            if self._stopping:
                return Answer(False, "the planner is stopping", status=BUSY)
            if len(self._pending) >= self.limit:
                return Answer(False, f"too many long solves: {len(self._pending)} range "
                                     f"plans are solving or waiting (long_solve_queue "
                                     f"{self.limit}); ask again when one is answered",
                              status=BUSY)
            if self._proc is None or not self._proc.is_alive():
                self._start()
            job_id = next(self._ids)
            slot = [threading.Event(), None]
            self._pending[job_id] = slot
            self._jobs.put((job_id, req, kwargs))
            n = len(self._pending)
        if on_queued is not None:
            on_queued(n)
        slot[0].wait()
        return slot[1]

    def stop(self):
        """End the worker (``STOP_WAIT`` s to leave, then SIGTERM, then SIGKILL) and answer
        the requests still in it."""
        with self._lock:
            self._stopping = True
            proc = self._proc
        if proc is not None:
            try:
                self._jobs.put(None)
                self._jobs.cancel_join_thread()  # exit does not wait for the pipe
            except (OSError, ValueError):
                pass
            proc.join(STOP_WAIT)
            if proc.is_alive():
                proc.terminate()
                proc.join(2.0)
            if proc.is_alive():
                proc.kill()
                proc.join(2.0)
        self._fail_all(proc, "the planner stopped before the long solve was done")
