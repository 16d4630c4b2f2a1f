"""The one rosbags typestore of the package, shared by the recorder (``bag_recorder``
writes with it) and the analyser (reads with it): ROS 2 Jazzy's standard types plus
robust_traj_interfaces, parsed from its .msg files."""
from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path


def interface_msg_dir() -> Path | None:
    """The robust_traj_interfaces ``msg/`` folder: the source tree's, else an installed
    one (``share/robust_traj_interfaces/msg`` under AMENT_PREFIX_PATH or this Python's
    prefix)."""
    here = Path(__file__).resolve().parents[2] / "robust_traj_interfaces" / "msg"
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    for d in [here] + [Path(p) / "share" / "robust_traj_interfaces" / "msg"
                       for p in prefixes + [sys.prefix]]:
        if (d / "Sway.msg").is_file():
            return d
    return None


@lru_cache(maxsize=1)
def interface_types() -> dict:
    """The robust_traj_interfaces message types parsed from their .msg files
    (``rosbags`` type dictionaries), empty when the files are not found."""
    from rosbags.typesys import get_types_from_msg
    d = interface_msg_dir()
    types = {}
    if d is not None:
        for f in sorted(d.glob("*.msg")):
            types.update(get_types_from_msg(f.read_text(), f"robust_traj_interfaces/msg/{f.stem}"))
    return types


def make_typestore():
    """A rosbags typestore of ROS 2 Jazzy's standard types plus robust_traj_interfaces."""
    from rosbags.typesys import Stores, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(interface_types())
    return store
