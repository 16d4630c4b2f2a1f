"""Errors the library raises: every one names what is wrong so a user can fix it."""

import math


ECHO_LIMIT = 200  # characters of user input a message or log line repeats


def clip(text, limit: int = ECHO_LIMIT) -> str:
    """``str(text)`` cut to ``limit`` characters, saying how much was left out: what a
    message or log line echoes of user input (a 1 MB name must not become a 1 MB line)."""
    s = str(text)
    if len(s) <= limit:
        return s
    return f"{s[:limit]}... ({len(s) - limit} more characters)"


class RobustTrajError(Exception):
    """Base class of the library's own errors."""


class InputError(RobustTrajError, ValueError):
    """Bad input: ``field`` names the offending argument or parameter."""

    def __init__(self, field: str, message: str):
        self.field = clip(field, 80)
        self.message = clip(message, 4 * ECHO_LIMIT)
        super().__init__(f"{self.field}: {self.message}")


class InfeasibleError(InputError):
    """A bound, a duration or a robust set that no plan can meet (proven before solving):
    ``field`` names the argument to change."""


class PlanningError(RobustTrajError):
    """The planner could not produce a verified plan (never a valid-looking trajectory)."""


class MissingDependencyError(RobustTrajError):
    """An optional package that a feature needs is not installed (the command exits 2);
    the message names the pip extra and the rosdep key that install it."""


# optional package -> (pip extra of setup.py, rosdep key of package.xml)
OPTIONAL_PACKAGES = {"rosbags": ("bags", "python3-rosbags-pip"),
                     "matplotlib": ("plot", "python3-matplotlib")}


def require(module: str, what: str):
    """Import the optional package ``module`` for ``what`` (a command or feature) and
    return it; MissingDependencyError, one line, when it cannot be imported."""
    import importlib
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        extra, key = OPTIONAL_PACKAGES[module]
        why = "" if getattr(exc, "name", None) == module else f" ({exc})"
        raise MissingDependencyError(
            f"{what} needs {module}, which is not installed{why}: pip install {module}, or "
            f"the pip extra {extra} (pip install '.[{extra}]' in the source folder; on a "
            f"ROS install rosdep's key {key})") from None


def check_number(field: str, value, positive=False, nonnegative=False, what="") -> float:
    """``value`` as a finite float, else InputError naming ``field`` (``what`` describes
    it in the message): the one input check of numbers used everywhere."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise InputError(field, f"must be a number, got {value!r}") from None
    if not math.isfinite(value):
        raise InputError(field, f"must be finite, got {value}")
    note = f" ({what})" if what else ""
    if positive and value <= 0:
        raise InputError(field, f"must be > 0{note}, got {value}")
    if nonnegative and value < 0:
        raise InputError(field, f"must be >= 0{note}, got {value}")
    return value
