"""Errors the library raises: every one names what is wrong so a user can fix it."""


class RobustTrajError(Exception):
    """Base class of the library's own errors."""


class InputError(RobustTrajError, ValueError):
    """Bad input: ``field`` names the offending argument or parameter."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class PlanningError(RobustTrajError):
    """The planner could not produce a verified plan (never a valid-looking trajectory)."""
