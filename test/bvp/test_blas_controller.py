"""The BLAS thread controller (threadpoolctl) walks the loaded libraries; built while
another thread of ours loads a compiled library, the two deadlock in the dynamic loader
(a planner_node's prebuild thread and a request once hung so, for good, ignoring
SIGTERM).  It is built once, and only while no library load of ours runs."""
import threading
import time

import pytest

from robust_traj.bvp import newton
from robust_traj.native.codegen import LOAD_LOCK


def test_the_controller_is_built_only_while_no_library_load_runs(monkeypatch):
    """With LOAD_LOCK held (a dlopen of ours under way) a first ``single_threaded_blas``
    waits; once the lock is released it builds the controller, and later calls reuse it."""
    if newton.ThreadpoolController is None:
        pytest.skip("threadpoolctl is not installed: there is no controller to build")
    monkeypatch.setattr(newton, "_blas_controller", None)
    done = threading.Event()

    def first_call():
        with newton.single_threaded_blas():
            pass
        done.set()

    with LOAD_LOCK:
        worker = threading.Thread(target=first_call, daemon=True)
        worker.start()
        time.sleep(0.3)
        assert not done.is_set() and newton._blas_controller is None
    worker.join(30)
    assert done.is_set() and newton._blas_controller is not None
    built = newton._blas_controller
    with newton.single_threaded_blas():
        pass
    assert newton._blas_controller is built
