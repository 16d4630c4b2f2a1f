"""The planner node as a process: its plan store and ``get_plan`` service, ``execute_plan``
by id or plant through it, and the long-solve worker that keeps ordinary requests
answered while range plans solve, refusing those beyond its queue limit."""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from ros_support import ClientNode, NodeProcess, pick_domain_id, plan_request, ros_env

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
CFG = ROOT / "config"
BIN = Path(sys.executable).parent
LONG = dict(plant="crane", range_parameters=["L1"], range_half_widths=[0.1],
            residual_tolerance=2e-3)  # about 8 s alone on the shared cores


class Planner:
    """planner_node (prebuild none, ``params``) and plant_node on a domain of their own."""

    def __init__(self, tmp: Path, *params):
        self.env = ros_env(pick_domain_id())
        args = ["--params-file", str(CFG / "planner.yaml"), "-p", "prebuild:=['']"]
        for p in params:
            args += ["-p", p]
        self.planner = NodeProcess("planner_node", args, self.env, tmp / "planner.log")
        self.plant = NodeProcess("plant_node", ["--params-file", str(CFG / "plant.yaml"),
                                                "-p", "rate_factor:=0"],
                                 self.env, tmp / "plant.log")
        self.client = ClientNode(int(self.env["ROS_DOMAIN_ID"]), "service_probe")

    def call(self, srv, name, req, timeout=120.0):
        return self.client.call(srv, name, req, timeout=timeout)

    def plan(self, **fields):
        from robust_traj_interfaces.srv import PlanMotion
        res = self.call(PlanMotion, "plan_motion", plan_request(**fields))
        assert res.success, res.message
        return res

    def reset(self):
        from std_srvs.srv import Trigger
        assert self.call(Trigger, "reset", Trigger.Request(), timeout=30).success

    def execute_plan(self, *args):
        t0 = time.monotonic()
        out = subprocess.run([str(BIN / "execute_plan"), *args], env=self.env,
                             capture_output=True, text=True, timeout=120)
        return out, time.monotonic() - t0

    def close(self):
        self.client.close()
        return {"planner": self.planner.stop(), "plant": self.plant.stop()}


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    s = Planner(tmp_path_factory.mktemp("store"), "plan_store_size:=3")
    yield s
    codes = s.close()
    assert codes == {"planner": 0, "plant": 0}, (codes, s.planner.output()[-3000:])


def test_get_plan_by_id_newest_of_a_plant_and_unknown(system):
    """``get_plan``: an older plan by id, the newest of a plant, and an unknown id refused
    with what the store keeps (3 plans here: the oldest is gone after a fourth)."""
    from robust_traj_interfaces.srv import GetPlan
    ids = [system.plan(plant=p).plan_id for p in ("crane", "beam", "crane", "joint")]
    old = system.call(GetPlan, "get_plan", GetPlan.Request(plan_id=ids[1]))
    assert old.success and old.plan.plan_id == ids[1] and old.plan.resolved.plant == "beam"
    assert old.plan.trajectory.header.frame_id == ids[1]
    crane = system.call(GetPlan, "get_plan", GetPlan.Request(plant="crane"))
    assert crane.success and crane.plan.plan_id == ids[2]
    newest = system.call(GetPlan, "get_plan", GetPlan.Request())
    assert newest.plan.plan_id == ids[3]
    gone = system.call(GetPlan, "get_plan", GetPlan.Request(plan_id=ids[0]))
    assert not gone.success
    assert gone.message.startswith(f"no plan {ids[0]}; the planner keeps the last 3 plans "
                                   f"/ 200000 points: 3 held"), gone.message


def test_execute_plan_by_old_id_by_plant_and_a_mistyped_id(system):
    """``execute_plan ID`` sends an older plan (the latched topic keeps only the newest);
    ``--plant crane`` after a beam plan sends the newest crane plan; a mistyped id fails
    within seconds, exit 1, saying what the planner keeps."""
    crane = system.plan(plant="crane").plan_id
    newer = system.plan(plant="crane").plan_id
    system.plan(plant="beam")
    system.reset()
    out, _ = system.execute_plan(crane)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"sent plan {crane} (crane, 301 points" in out.stdout, out.stdout
    system.reset()
    out, _ = system.execute_plan("--plant", "crane")
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"sent plan {newer} (crane" in out.stdout, out.stdout
    out, took = system.execute_plan(crane + "x")
    assert out.returncode == 1, out.stdout + out.stderr
    assert f"no plan {crane}x; the planner keeps the last 3 plans" in out.stderr, out.stderr
    assert took < 20, took  # process start and discovery; the old path waited 62 s


@pytest.mark.parametrize("limit", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_long_solves_leave_ordinary_requests_answered_and_are_limited(tmp_path, limit):
    """``limit`` range plans in the worker (long_solve_queue ``limit``) and an ordinary plan
    asked after them: the ordinary one is answered first; one more range plan, asked
    while they are in the worker, is refused at once naming the limit (error_code BUSY);
    the range plans in the worker are all answered with plans."""
    from robust_traj_interfaces.srv import PlanMotion
    s = Planner(tmp_path, f"long_solve_queue:={limit}")
    try:
        s.plan(plant="crane")  # the service is up; the worker has started meanwhile
        answers, lock = [], threading.Lock()
        # every client's participant discovered the service before the long solves start:
        # the race is the queue's, not a new participant's discovery on a loaded machine
        clients = {label: ClientNode(int(s.env["ROS_DOMAIN_ID"]), f"c_{label}")
                   for label in [f"long{k}" for k in range(1, limit + 1)] + ["ordinary"]}
        ready = {label: c.node.create_client(PlanMotion, "plan_motion")
                 for label, c in clients.items()}
        for client in ready.values():
            assert client.wait_for_service(timeout_sec=60)

        def ask(label, fields):
            future = ready[label].call_async(plan_request(**fields))
            clients[label].executor.spin_until_future_complete(future, timeout_sec=300)
            res = future.result()
            with lock:
                answers.append((label, res))
        longs = [f"long{k}" for k in range(1, limit + 1)]
        threads = [threading.Thread(target=ask, args=(label, LONG)) for label in longs]
        for t in threads:
            t.start()
        assert s.client.spin(
            lambda: f"long-solve worker: {limit} in it" in s.planner.output(), 60), \
            s.planner.output()
        beyond = s.call(PlanMotion, "plan_motion", plan_request(**LONG))
        # the plant planned above: its problem is built in this process, so the race
        # is the queue's, not a first build's (a fresh beam problem, built while the
        # worker's IPOPT took the other core, once came after the first range plan)
        ordinary = threading.Thread(target=ask, args=("ordinary", dict(plant="crane")))
        ordinary.start()
        for t in threads + [ordinary]:
            t.join(320)
    finally:
        for c in locals().get("clients", {}).values():
            c.close()
        codes = s.close()
    assert not beyond.success and len(beyond.trajectory.points) == 0
    assert beyond.error_code == PlanMotion.Response.BUSY  # transient: ask again
    assert f"too many long solves: {limit} range plans are solving or waiting " \
           f"(long_solve_queue {limit})" in beyond.message, beyond.message
    order = [label for label, _ in answers]
    assert order[0] == "ordinary" and sorted(order[1:]) == longs, order
    for label, res in answers:
        assert res.success and res.error_code == PlanMotion.Response.SUCCESS, \
            (label, res.message)
    assert "range (L1 +-10 %)" in dict(answers)["long1"].message
    assert codes == {"planner": 0, "plant": 0}, codes


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


RSS_GROWTH_MB = 60  # allowed growth from the 6th to the 30th plan: the store holds 200000
# points serialised (about 10 MB) plus the allocator's slack; measured 19 MB (187 -> 206)


@pytest.mark.slow
def test_memory_stays_bounded_after_many_large_plans(tmp_path):
    """30 crane plans of 20000 points each (max_points) through a planner node process:
    its resident memory after the 30th is within RSS_GROWTH_MB of that after the 6th
    (the plan store keeps 200000 points, the topic's history one plan), and the store
    answers for the newest plans and not the oldest."""
    from robust_traj_interfaces.srv import GetPlan
    s = Planner(tmp_path)
    try:
        dt = 3.0 / 19999
        ids, rss = [], {}
        for k in range(30):
            res = s.plan(plant="crane", duration=3.0, sample_period=dt)
            assert len(res.trajectory.points) == 20000
            ids.append(res.plan_id)
            rss[k + 1] = _rss_mb(s.planner.proc.pid)
        print(f"planner VmRSS (MB) after plans 1, 6, 10, 20, 30: "
              f"{[round(rss[k]) for k in (1, 6, 10, 20, 30)]}")
        assert rss[30] - rss[6] < RSS_GROWTH_MB, rss
        kept = s.call(GetPlan, "get_plan", GetPlan.Request(plan_id=ids[-10]))
        assert kept.success and len(kept.plan.trajectory.points) == 20000
        gone = s.call(GetPlan, "get_plan", GetPlan.Request(plan_id=ids[-11]))
        assert not gone.success and "10 held (200000 points)" in gone.message, gone.message
    finally:
        codes = s.close()
    assert codes == {"planner": 0, "plant": 0}, codes


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


@pytest.mark.parametrize("sig", ["SIGINT", pytest.param("SIGTERM", marks=pytest.mark.slow)])
def test_a_stop_signal_during_a_long_solve_ends_the_worker_and_exits_0(tmp_path, sig):
    """SIGINT (a terminal's Ctrl-C, to the whole process group) or SIGTERM while a range
    plan solves in the worker: the planner exits 0 within seconds and its worker process
    is gone."""
    import re
    import signal

    from robust_traj_interfaces.srv import PlanMotion
    s = Planner(tmp_path)
    try:
        s.plan(plant="crane")
        req = plan_request(**LONG)
        client = s.client.node.create_client(PlanMotion, "plan_motion")
        client.call_async(req)
        assert s.client.spin(lambda: "long-solve worker: 1 in it" in s.planner.output(),
                             60), s.planner.output()
        pid = int(re.search(r"long-solve worker: 1 in it \(at most \d+; pid (\d+)\)",
                            s.planner.output()).group(1))
        assert _alive(pid)
        t0 = time.monotonic()
        s.planner.send_signal(getattr(signal, sig))
        s.planner.proc.wait(20)
        took = time.monotonic() - t0
        assert s.planner.proc.returncode == 0, s.planner.output()[-3000:]
        assert took < 10, took
        assert s.client.spin(lambda: not _alive(pid), 5) and not _alive(pid)
    finally:
        codes = s.close()
    assert codes["plant"] == 0 and codes["planner"] == 0, codes


@pytest.mark.slow
def test_a_killed_worker_refuses_its_request_and_a_new_one_serves_the_next(tmp_path):
    """The worker killed (SIGKILL) during a range plan: that request is refused saying the
    worker stopped (error_code INTERNAL_ERROR), never a plan; the next range request
    starts a new worker and is answered with a plan."""
    import re
    import signal

    from robust_traj_interfaces.srv import PlanMotion
    s = Planner(tmp_path)
    try:
        client = s.client.node.create_client(PlanMotion, "plan_motion")
        assert client.wait_for_service(timeout_sec=30)
        fut = client.call_async(plan_request(**LONG))
        assert s.client.spin(lambda: "long-solve worker: 1 in it" in s.planner.output(),
                             60), s.planner.output()
        pid = int(re.search(r"long-solve worker: 1 in it \(at most \d+; pid (\d+)\)",
                            s.planner.output()).group(1))
        os.kill(pid, signal.SIGKILL)
        assert s.client.spin(fut.done, 30)
        res = fut.result()
        assert not res.success and len(res.trajectory.points) == 0
        assert res.error_code == PlanMotion.Response.INTERNAL_ERROR
        assert "the long-solve worker stopped (exit code -9) before answering" in res.message
        again = s.plan(**LONG)
        assert "range (L1 +-10 %)" in again.message
        pids = re.findall(r"long-solve worker: 1 in it \(at most \d+; pid (\d+)\)",
                          s.planner.output())
        assert len(pids) == 2 and pids[1] != pids[0], pids
    finally:
        codes = s.close()
    assert codes == {"planner": 0, "plant": 0}, codes


def test_a_queue_limit_that_could_hold_every_thread_is_refused_at_start(tmp_path):
    """long_solve_queue 4 with 4 executor threads: requests waiting for the worker could
    hold every thread, so the node does not start (exit 2, the reason)."""
    s = Planner(tmp_path, "long_solve_queue:=4", "threads:=4")
    try:
        s.planner.proc.wait(60)
        out = s.planner.output()
    finally:
        s.close()
    assert s.planner.proc.returncode == 2, out
    assert "cannot start: long_solve_queue: must be below the executor's threads (4)" in out
