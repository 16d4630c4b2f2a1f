"""demo.launch.py's argument checks (robust_traj.apps.launch_args): a rate_factor that is
not a number >= 0, a parameter file that does not exist, cannot be read, is not YAML or
has no section for its node is refused naming the argument; the package's own files
pass.  The launch file creates its Node actions only after those checks (its AST: every
``Node(...)`` is in the function given to OpaqueFunction, after ``check_launch_arguments``),
so a bad argument starts no node.  ``launch`` / ``launch_ros`` have no wheel on PyPI (no
``ros-jazzy-launch*`` distribution), so the launch itself is not run here."""
from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

from robust_traj.apps.launch_args import (LaunchArgumentError, check_launch_arguments,
                                          check_params_file, check_rate_factor)

ROOT = Path(__file__).resolve().parents[2]
CFG = ROOT / "config"
LAUNCH = ROOT / "launch" / "demo.launch.py"


def good(**changes):
    values = {"planner_params": str(CFG / "planner.yaml"),
              "plant_params": str(CFG / "plant.yaml"), "rate_factor": "1.0"}
    values.update(changes)
    return values


def test_the_package_files_and_defaults_pass():
    """The shipped config files and rate_factor 1.0 / 0 are accepted."""
    out = check_launch_arguments(good())
    assert out == {"planner_params": str((CFG / "planner.yaml").resolve()),
                   "plant_params": str((CFG / "plant.yaml").resolve()), "rate_factor": 1.0}
    assert check_launch_arguments(good(rate_factor="0"))["rate_factor"] == 0.0


@pytest.mark.parametrize("text", ["abc", "", "-1", "nan", "inf", "1,5"])
def test_a_bad_rate_factor_is_refused(text):
    """rate_factor:=abc (and others not a finite number >= 0): refused naming it."""
    with pytest.raises(LaunchArgumentError, match=r"^rate_factor: must be"):
        check_launch_arguments(good(rate_factor=text))
    assert check_rate_factor(" 2.5 ") == 2.5


def _file(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_bad_parameter_files_are_refused(tmp_path):
    """A mistyped path, a directory, an unreadable file, broken YAML, a list, a file
    without the node's section or without ros__parameters: refused naming the argument
    and saying what is wrong."""
    cases = {
        "/nonexistent.yaml": "no such file",
        str(tmp_path): "not a file",
        _file(tmp_path, "broken.yaml", "plant: [unclosed\n"): "not valid YAML",
        _file(tmp_path, "list.yaml", "- 1\n- 2\n"): "must hold a mapping",
        _file(tmp_path, "other.yaml", "planner:\n  ros__parameters: {}\n"):
            "no section for the plant node",
        _file(tmp_path, "flat.yaml", "plant:\n  rate_factor: 1.0\n"): "ros__parameters",
        "": "is empty",
    }
    for path, why in cases.items():
        with pytest.raises(LaunchArgumentError, match=r"^plant_params: ") as exc:
            check_launch_arguments(good(plant_params=path))
        assert why in str(exc.value), (path, str(exc.value))
    if os.geteuid() != 0:  # root reads any file
        locked = _file(tmp_path, "locked.yaml", "plant:\n  ros__parameters: {}\n")
        os.chmod(locked, 0)
        with pytest.raises(LaunchArgumentError, match="cannot be read"):
            check_params_file("plant_params", locked, "plant")


def test_wildcard_and_namespaced_sections_pass(tmp_path):
    """``/**:`` and ``/ns/plant:`` sections are the node's too (as ROS reads them)."""
    for text in ("/**:\n  ros__parameters: {rate_factor: 1.0}\n",
                 "/robot/plant:\n  ros__parameters: {}\n"):
        path = _file(tmp_path, "p.yaml", text)
        assert check_params_file("plant_params", path, "plant") == str(Path(path).resolve())


def test_a_long_path_is_clipped_in_the_message():
    """A 1 MB path argument gives a short message."""
    with pytest.raises(LaunchArgumentError) as exc:
        check_launch_arguments(good(planner_params="/x" * 500_000))
    assert len(str(exc.value)) < 1000


def _calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def test_the_launch_file_creates_nodes_only_after_the_checks():
    """In demo.launch.py no Node is created in generate_launch_description; every
    ``Node(...)`` call is inside the function handed to OpaqueFunction, which calls
    check_launch_arguments first, and the nodes get the checked values (not raw
    LaunchConfigurations)."""
    tree = ast.parse(LAUNCH.read_text())
    funcs = {f.name: f for f in tree.body if isinstance(f, ast.FunctionDef)}
    gen = funcs["generate_launch_description"]
    assert not _calls(gen, "Node")
    (opaque,) = _calls(gen, "OpaqueFunction")
    target = next(k.value.id for k in opaque.keywords if k.arg == "function")
    body = funcs[target]
    nodes = _calls(body, "Node")
    assert len(nodes) == 2
    (check,) = _calls(body, "check_launch_arguments")
    assert all(check.lineno < n.lineno for n in nodes)
    outside = [n for f in funcs.values() if f is not body for n in _calls(f, "Node")]
    assert not outside and not _calls(ast.Module(body=[s for s in tree.body if not
                                                       isinstance(s, ast.FunctionDef)],
                                                 type_ignores=[]), "Node")
    for n in nodes:
        assert not _calls(n, "LaunchConfiguration")
