"""The checks of ``launch/demo.launch.py``'s arguments, made before any node starts (no ROS
import): ``rate_factor`` a number >= 0, ``planner_params`` and ``plant_params`` existing,
readable YAML files of ROS parameters with the node's section (``planner`` / ``plant``,
or a ``/**`` wildcard, with ``ros__parameters``).  A bad argument is a LaunchArgumentError
naming it, and the launch then starts nothing (a node already started would be orphaned
when ``ros2 launch`` exits on the error)."""
from __future__ import annotations

import math
import os
from pathlib import Path

import yaml

from ..errors import InputError, clip

# launch argument -> the node whose parameters the file holds
PARAMETER_FILES = {"planner_params": "planner", "plant_params": "plant"}


class LaunchArgumentError(InputError):
    """A launch argument that cannot be used; ``field`` names it."""


def check_rate_factor(text) -> float:
    """``rate_factor`` as a float >= 0 (simulated seconds per wall second; 0: as fast as
    it can)."""
    try:
        value = float(str(text).strip())
    except ValueError:
        raise LaunchArgumentError("rate_factor", f"must be a number >= 0 (simulated seconds "
                                                 f"per wall second, 0: as fast as it can), "
                                                 f"got {clip(repr(text))}") from None
    if not math.isfinite(value) or value < 0:
        raise LaunchArgumentError("rate_factor", f"must be a finite number >= 0, got "
                                                 f"{clip(text)}")
    return value


def _section(data: dict, node: str):
    """The node's section of a parameter file: ``node``, ``/node``, ``/**`` or ``**``, or
    a namespaced ``/ns/node``; None when there is none."""
    for key in (node, f"/{node}", "/**", "**"):
        if key in data:
            return data[key]
    for key, value in data.items():
        if isinstance(key, str) and key.rstrip("/").endswith(f"/{node}"):
            return value
    return None


def check_params_file(argument: str, path, node: str) -> str:
    """``path`` (the value of ``argument``) as an absolute path to a readable YAML file of
    ROS parameters with a section for ``node`` holding ``ros__parameters``."""
    text = str(path).strip()
    if not text:
        raise LaunchArgumentError(argument, "is empty: give the parameter file of the "
                                            f"{node} node")
    p = Path(os.path.expanduser(text))
    where = clip(text)
    try:
        exists, is_file = p.exists(), p.is_file()
    except OSError as exc:  # e.g. a name too long
        raise LaunchArgumentError(argument, f"{where}: {exc.strerror}") from None
    if not exists:
        raise LaunchArgumentError(argument, f"{where}: no such file")
    if not is_file:
        raise LaunchArgumentError(argument, f"{where}: not a file")
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise LaunchArgumentError(argument, f"{where}: cannot be read ({exc.strerror})") \
            from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise LaunchArgumentError(argument, f"{where}: not valid YAML ({clip(exc)})") \
            from None
    if not isinstance(data, dict):
        raise LaunchArgumentError(argument, f"{where}: must hold a mapping of node names "
                                            f"to their ros__parameters")
    section = _section(data, node)
    if section is None:
        keys = ", ".join(clip(k, 40) for k in list(data)[:10])
        raise LaunchArgumentError(argument, f"{where}: no section for the {node} node (a "
                                            f"'{node}:' or '/**:' key; found: {keys})")
    if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"),
                                                       dict):
        raise LaunchArgumentError(argument, f"{where}: the {node} section must hold a "
                                            f"'ros__parameters:' mapping")
    return str(p.resolve())


def check_launch_arguments(values: dict) -> dict:
    """The launch arguments (strings, as ``LaunchConfiguration.perform`` gives them)
    checked: {"planner_params": path, "plant_params": path, "rate_factor": float}."""
    out = {arg: check_params_file(arg, values.get(arg, ""), node)
           for arg, node in PARAMETER_FILES.items()}
    out["rate_factor"] = check_rate_factor(values.get("rate_factor", ""))
    return out
