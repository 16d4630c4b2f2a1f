"""Shutdown: every node — planner_node, plant_node, bag_recorder —
exits 0 with no traceback, no ``[ERROR]`` / ``[FATAL]`` line and no KeyboardInterrupt after
one SIGINT, after two SIGINTs to its process group 10 ms or 200 ms apart (a terminal's
Ctrl-C reaches every process of the group, then ``ros2 launch`` forwards its own), and after
SIGTERM; idle, and busy: the plant executing a planner trajectory, the planner solving
robust requests in its worker threads, the recorder recording the moving plant.  The
recorder's bag is complete and readable each time.

The three nodes run as separate processes on a domain of their own and are signalled
together, as ``ros2 launch`` does.  A further test drives ``run_node`` in a small process
of its own that signals itself during ``rclpy.init``, during the node's construction and
during the cleanup."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros_support import (NodeProcess, pick_domain_id, plan_request, ros_env, spin_until,
                         wait_for_proc)

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
CFG = ROOT / "config"

# signal patterns: (delay before, signal), sent to every node's process group
PATTERNS = {
    "sigint": [(0.0, signal.SIGINT)],
    "sigint-twice-10ms": [(0.0, signal.SIGINT), (0.01, signal.SIGINT)],
    "sigint-twice-200ms": [(0.0, signal.SIGINT), (0.2, signal.SIGINT)],
    "sigterm": [(0.0, signal.SIGTERM)],
}
# the default run: the launch Ctrl-C (two SIGINTs) and SIGTERM on busy nodes, one SIGINT
# on idle ones; the rest of the matrix is `slow`
FAST = {("busy", "sigint-twice-10ms"), ("busy", "sigterm"), ("idle", "sigint")}
CASES = [pytest.param(state, pattern, id=f"{state}-{pattern}",
                      marks=() if (state, pattern) in FAST else pytest.mark.slow)
         for state in ("idle", "busy") for pattern in PATTERNS]

# what a clean stop never prints
FORBIDDEN = ("Traceback", "KeyboardInterrupt", "[ERROR]", "[FATAL]",
             "exception was never retrieved", "Exception ignored")
EXIT_BOUND = 10.0  # s from the first signal to the exit: "within a few seconds"
ROBUST_REQUESTS = 2  # robust crane solves in flight (60 s moves: 1.2-1.5 s each alone,
#                      a warm cache and the prebuilt problem load in milliseconds)


def forbidden_lines(text: str) -> list:
    return [line for line in text.splitlines() if any(f in line for f in FORBIDDEN)]


class Nodes:
    """planner_node, plant_node (real time, so a move lasts its 3 s plus the residual
    window) and bag_recorder as processes, and a client node on a context of its own (the
    session's ros_system keeps the default one)."""

    def __init__(self, tmp: Path, storage: str):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from trajectory_msgs.msg import JointTrajectory

        from robust_traj.ros.qos import SERVICE_QOS
        from robust_traj_interfaces.srv import PlanMotion

        self.domain_id = pick_domain_id()
        env = ros_env(self.domain_id)
        self.bag = tmp / "bag"
        self.procs = {
            "planner": NodeProcess("planner_node",
                                   ["--params-file", str(CFG / "planner.yaml")],
                                   env, tmp / "planner.log"),
            "plant": NodeProcess("plant_node", ["--params-file", str(CFG / "plant.yaml"),
                                                "-p", "rate_factor:=1.0"],
                                 env, tmp / "plant.log"),
            "recorder": NodeProcess("bag_recorder", ["-p", f"output:={self.bag}",
                                                     "-p", f"storage:={storage}"],
                                    env, tmp / "recorder.log"),
        }
        try:
            self.context = Context()
            rclpy.init(context=self.context, domain_id=self.domain_id)
            self.node = Node("shutdown_test", context=self.context)
            self.executor = SingleThreadedExecutor(context=self.context)
            self.executor.add_node(self.node)
            self.client = self.node.create_client(PlanMotion, "plan_motion",
                                                  qos_profile=SERVICE_QOS)
            self.trajectory_pub = self.node.create_publisher(JointTrajectory, "trajectory",
                                                             10)
        except BaseException:
            self.kill()
            raise

    def logs(self) -> str:
        return "\n".join(f"--- {n}:\n{p.output()}" for n, p in self.procs.items())

    def spin_until(self, predicate, timeout: float):
        return spin_until(None, predicate, timeout, self.executor)

    def spin_for(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def wait_ready(self):
        """The service answers, the plant simulates, the recorder has subscribed to every
        topic (plans from the planner, the rest from the plant)."""
        assert self.client.wait_for_service(timeout_sec=30), self.logs()
        assert self.spin_until(lambda: "simulating" in self.procs["plant"].output(), 30), \
            self.logs()
        topics = ("/plans", "/sway", "/joint_states", "/move_summary")
        assert self.spin_until(lambda: all(f"subscribed to {t} " in
                                           self.procs["recorder"].output()
                                           for t in topics), 30), self.logs()

    def request(self, **fields):
        return plan_request(**fields)

    def make_busy(self):
        """The plant executing a nominal crane plan from the planner (recorded), the planner
        solving robust requests: returns the futures of those requests."""
        future = self.client.call_async(self.request(plant="crane"))
        assert self.spin_until(future.done, 120), self.logs()
        res = future.result()
        assert res.success, res.message
        assert self.spin_until(lambda: self.trajectory_pub.get_subscription_count() > 0,
                               15), self.logs()
        # matched on this side need not mean matched on the plant's: a volatile sample
        # sent before its reader knows this writer is dropped (seen twice in loaded runs),
        # so give discovery a moment, and publish once more if it still went missing
        self.spin_for(0.5)
        plant = self.procs["plant"]
        logged = lambda: f"trajectory {res.plan_id}" in plant.output()  # noqa: E731
        self.trajectory_pub.publish(res.trajectory)
        if not self.spin_until(logged, 5):
            self.trajectory_pub.publish(res.trajectory)
        assert self.spin_until(logged, 15), self.logs()
        assert "refused" not in plant.output(), self.logs()
        robust = self.request(plant="crane", uncertain_parameters=["L1"], beta=20.0,
                              duration=60.0)
        solving = [self.client.call_async(robust) for _ in range(ROBUST_REQUESTS)]
        self.spin_for(0.7)  # the requests reach the planner's workers; sway is recorded
        # still busy: the move (3 s + 3 s window at real time) has not ended, no robust
        # answer yet
        assert f"move {res.plan_id} done" not in plant.output(), self.logs()
        assert not any(f.done() for f in solving), "a robust solve ended before the signal"
        return res.plan_id

    def signal_all(self, pattern) -> float:
        """Send the pattern to every node's process group; returns the first signal's
        time."""
        t0 = None
        for delay, sig in pattern:
            time.sleep(delay)
            t0 = t0 or time.monotonic()
            for p in self.procs.values():
                p.send_signal(sig)
        return t0

    def wait_exits(self, t0: float, timeout: float = 30.0) -> dict:
        """name -> (exit status, seconds from t0); a process still running after
        ``timeout`` is killed (status None)."""
        out = {}
        for name, p in self.procs.items():
            try:
                p.proc.wait(max(0.1, t0 + timeout - time.monotonic()))
                out[name] = (p.proc.returncode, time.monotonic() - t0)
            except subprocess.TimeoutExpired:
                p.send_signal(signal.SIGKILL)
                p.proc.wait(5)
                out[name] = (None, time.monotonic() - t0)
        return out

    def close(self):
        import rclpy
        try:
            self.executor.shutdown()
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
        finally:
            self.kill()

    def kill(self):
        for p in self.procs.values():
            if p.alive():
                p.send_signal(signal.SIGKILL)
                p.proc.wait(5)
            p.log.close()


def read_bag(path: Path) -> dict:
    """topic -> messages read back and deserialised; the bag must open, list its topics
    with counts matching what is read, and every message must deserialise."""
    from robust_traj.bags.reader import open_bag
    from robust_traj.bags.typestore import make_typestore
    assert (path / "metadata.yaml").is_file(), f"{path}: no metadata.yaml"
    store = make_typestore()
    reader = open_bag(path)
    try:
        counts = {c.topic: 0 for c in reader.connections}
        for conn, _, raw in reader.messages():
            store.deserialize_cdr(raw, conn.msgtype)
            counts[conn.topic] += 1
        assert sum(counts.values()) == reader.message_count, (counts, reader.message_count)
        for topic, info in reader.topics.items():
            assert counts[topic] == info.msgcount, (topic, counts[topic], info.msgcount)
    finally:
        reader.close()
    return counts


@pytest.mark.parametrize("state, pattern", CASES)
def test_every_node_exits_0_cleanly(tmp_path, state, pattern):
    """All three nodes, signalled together with ``pattern`` while ``state``: exit status 0
    within EXIT_BOUND s, nothing FORBIDDEN in any node's output, a complete bag."""
    # both storage plugins close on the stop path (sqlite3 writes its metadata at close,
    # mcap its summary and footer)
    storage = "sqlite3" if pattern == "sigint-twice-200ms" else "mcap"
    nodes = Nodes(tmp_path, storage)
    try:
        nodes.wait_ready()
        if state == "busy":
            nodes.make_busy()
        else:
            nodes.spin_for(0.5)
        t0 = nodes.signal_all(PATTERNS[pattern])
        exits = nodes.wait_exits(t0)
        outputs = {n: p.output() for n, p in nodes.procs.items()}
        logs = nodes.logs()
    finally:
        nodes.close()
    problems = []
    for name, (code, seconds) in exits.items():
        if code != 0:
            problems.append(f"{name}: exit status {code} after {seconds:.2f} s")
        elif seconds > EXIT_BOUND:
            problems.append(f"{name}: exited only {seconds:.2f} s after the signal")
        bad = forbidden_lines(outputs[name])
        if bad:
            problems.append(f"{name} printed: {bad[:5]}")
    assert not problems, "\n".join(problems) + "\n" + logs
    assert "closed " in outputs["recorder"], logs
    counts = read_bag(nodes.bag)
    if state == "busy":
        # the nominal plan (latched), and the moving plant's streams
        for topic in ("/plans", "/sway", "/joint_states"):
            assert counts.get(topic, 0) > 0, (counts, logs)


# a process whose run_node gets signals at chosen moments: SIGINT and SIGTERM during
# rclpy.init, during the node's construction, during its stop and destroy_node
PHASE_SCRIPT = r'''
import os, signal, sys, time
import rclpy
from rclpy.node import Node
from robust_traj.ros import spin

phase = sys.argv[1]

def signals(*sigs):
    for s in sigs:
        os.kill(os.getpid(), s)
        time.sleep(0.01)

real_init = rclpy.init
def init(*args, **kwargs):
    if phase == "init":
        signals(signal.SIGINT, signal.SIGINT, signal.SIGTERM)
    return real_init(*args, **kwargs)
rclpy.init = init

class Probe(Node):
    def __init__(self):
        super().__init__("probe")
        if phase == "construction":
            signals(signal.SIGINT, signal.SIGTERM)
            time.sleep(0.2)
        elif phase == "cleanup":  # stopped once the node spins
            self.create_timer(0.3, lambda: signals(signal.SIGINT))
        print("built", flush=True)

    def stop(self):
        print("stop", flush=True)
        if phase == "cleanup":
            signals(signal.SIGINT, signal.SIGINT, signal.SIGTERM)
            time.sleep(0.2)

    def destroy_node(self):
        if phase == "cleanup":
            signals(signal.SIGINT, signal.SIGTERM)
        super().destroy_node()
        print("destroyed", flush=True)

spin.run_node(Probe, name="probe")
print("returned", flush=True)
'''


@pytest.mark.parametrize("phase", ["init", "construction", "cleanup"])
def test_signals_during_init_construction_and_cleanup(tmp_path, phase):
    """A signal that lands outside the spin loop (a second Ctrl-C while the node still
    starts or already stops) only stops the node: it is built, stopped and destroyed,
    run_node returns, status 0, no traceback."""
    script = tmp_path / "phase.py"
    script.write_text(PHASE_SCRIPT)
    out = subprocess.run([sys.executable, str(script), phase], cwd=str(ROOT),
                         env=ros_env(pick_domain_id()), capture_output=True, text=True,
                         timeout=60)
    text = out.stdout + out.stderr
    assert out.returncode == 0, text
    assert not forbidden_lines(text), text
    assert out.stdout.split() == ["built", "stop", "destroyed", "returned"], text


# shared objects the node's heavy imports load (numpy, casadi, rclpy), never the
# interpreter's start-up or the entry point (which imports only ``signal``)
HEAVY_LIBRARIES = ("_multiarray_umath", "_casadi", "_rclpy_pybind11", "librcl")


def wait_for_heavy_import(pid: int, timeout: float = 30.0) -> bool:
    """True once the process maps one of HEAVY_LIBRARIES (/proc/PID/maps): its entry
    point has run and the node's module is being imported."""
    return wait_for_proc(pid, "maps", lambda maps: any(name in maps
                                                       for name in HEAVY_LIBRARIES),
                         timeout)


@pytest.mark.parametrize("executable", ["planner_node", "plant_node", "bag_recorder"])
@pytest.mark.parametrize("delay", [0.0, 0.3])
def test_a_signal_while_the_node_still_imports(tmp_path, executable, delay):
    """Ctrl-C while the console script still imports the node's module (rclpy, casadi):
    status 0, no KeyboardInterrupt traceback (the entry point catches the stop signals
    before it imports anything heavy).  The signal goes ``delay`` s after the first heavy
    library is mapped, not after a fixed time from the start: on a loaded machine the
    interpreter's own start-up (before any code of the package runs, where Python's
    default Ctrl-C handler applies) can take longer than a fixed delay."""
    proc = start_node(executable, tmp_path, pick_domain_id())
    assert wait_for_heavy_import(proc.proc.pid), proc.log_path.read_text()
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    assert_exits_cleanly(proc)


def start_node(executable: str, tmp_path, domain_id: int) -> NodeProcess:
    """``executable`` started alone on ``domain_id`` (the recorder into tmp_path/bag)."""
    extra = ["-p", f"output:={tmp_path / 'bag'}"] if executable == "bag_recorder" else []
    return NodeProcess(executable, extra, ros_env(domain_id), tmp_path / "node.log")


def assert_exits_cleanly(proc: NodeProcess):
    """The signalled ``proc`` exits with status 0 within EXIT_BOUND s (then it is stopped
    whatever happened), nothing FORBIDDEN in its output."""
    try:
        code = proc.proc.wait(timeout=EXIT_BOUND)
    finally:
        proc.stop()
    text = proc.log_path.read_text()
    assert code == 0, text
    assert not forbidden_lines(text), text


SWALLOWING_MODULE = r'''
import os, signal, time
try:  # as casadi does around ``from numpy import ...``: a bare except
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.5)
except:  # noqa: E722
    pass


def main():
    print("main ran")
    return 0
'''


def test_a_signal_swallowed_during_the_import_still_stops(tmp_path):
    """A SIGINT during a node's import, where a library catches everything (seen once in
    CI when the entry point raised SystemExit into the import: plant_node, signalled
    0.3 s into its imports, swallowed it and ran on, deaf to it, for 10 s).  The entry
    point notes the signal (it raises nothing into the import now): the module's
    ``main`` is not run and the status is 0."""
    pkg = tmp_path / "swallowing"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "node.py").write_text(SWALLOWING_MODULE)
    code = ("import sys; sys.path.insert(0, sys.argv[1]); "
            "from robust_traj.ros.entry import _run; sys.exit(_run('swallowing.node'))")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], cwd=str(ROOT),
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "main ran" not in out.stdout, out.stdout
    assert not forbidden_lines(out.stdout + out.stderr), out.stdout + out.stderr
