"""The tests' ROS domain guard (ros_support.pick_domain_id): a domain on which another
participant's node is seen is never chosen, and a chosen domain stays visibly taken for
other test sessions on the host."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ros_support import (HELD, foreign_nodes, pick_domain_id, release_domain, ros_env,
                         worker_domains)

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent

FOREIGN = r'''
import sys, rclpy
from rclpy.node import Node
rclpy.init()
node = Node("someone_elses_planner")
print("up", flush=True)
try:
    rclpy.spin(node)
except BaseException:
    pass
'''


def _stop(proc) -> None:
    """End the foreign process: SIGTERM, and SIGKILL if it has not gone in 10 s (a loaded
    machine may still be starting it; its exit is not what these tests judge)."""
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)


def _free_domain() -> int:
    """A domain on which no one is seen, not held by this process."""
    domain = pick_domain_id()
    release_domain(domain)
    return domain


@pytest.mark.slow
def test_a_domain_with_a_foreign_node_is_skipped():
    """A node of another process (as another user's running system) on the first
    candidate domain: the guard sees it there and chooses the next candidate, on which
    it sees no one."""
    taken = _free_domain()
    proc = subprocess.Popen([sys.executable, "-c", FOREIGN], env=ros_env(taken),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout.readline().strip() == "up"
        assert "/someone_elses_planner" in foreign_nodes(taken, seconds=10.0)
        others = [d for d in worker_domains() if d != taken and d not in HELD]
        chosen = pick_domain_id([taken] + others, seconds=10.0)
        assert chosen != taken and chosen in others
        assert chosen in HELD and taken not in HELD
    finally:
        _stop(proc)


@pytest.mark.slow
def test_every_candidate_taken_is_an_error():
    """With a foreign node on the only candidate, no domain is chosen: RuntimeError naming
    the domain and the node seen (a test never falls back to a used domain)."""
    taken = _free_domain()
    proc = subprocess.Popen([sys.executable, "-c", FOREIGN], env=ros_env(taken),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert proc.stdout.readline().strip() == "up"
        with pytest.raises(RuntimeError, match="someone_elses_planner"):
            pick_domain_id([taken], seconds=10.0)
    finally:
        _stop(proc)


def test_a_chosen_domain_is_seen_as_taken_by_another_session():
    """The domain a session picked keeps its probe node: another process's guard (as a
    second `make test` on the host) sees it and would not choose that domain."""
    domain = pick_domain_id()
    code = (f"import sys; sys.path.insert(0, {str(HERE)!r}); "
            f"from ros_support import foreign_nodes; print(foreign_nodes({domain}, 10.0))")
    out = subprocess.run([sys.executable, "-c", code], env=ros_env(0), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "domain_guard_" in out.stdout and f"_{domain}" in out.stdout, out.stdout


def test_the_workers_of_one_run_pick_from_disjoint_domains(monkeypatch):
    """Under pytest-xdist each worker draws from its own slice of the candidates (two
    workers: 1-50 and 51-100), so no two workers' systems share a domain; without xdist
    the whole range."""
    slices = []
    for worker in ("gw0", "gw1"):
        monkeypatch.setenv("PYTEST_XDIST_WORKER", worker)
        monkeypatch.setenv("PYTEST_XDIST_WORKER_COUNT", "2")
        slices.append(set(worker_domains()))
    assert slices[0] == set(range(1, 51)) and slices[1] == set(range(51, 101))
    monkeypatch.delenv("PYTEST_XDIST_WORKER")
    monkeypatch.delenv("PYTEST_XDIST_WORKER_COUNT")
    assert set(worker_domains()) == set(range(1, 101))
