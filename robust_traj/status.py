"""What became of a request: one set of names for the planner's results, the service's
answers, the CLI's JSON (``"status"``) and the ROS response (``PlanMotion.error_code``,
whose constants carry the same names).

Each status is a ``str`` equal to its own name (``SUCCESS == "SUCCESS"``), so it
compares, prints and serialises as the ROS constant's name.
"""
from enum import Enum


class Status(str, Enum):
    """The outcome of a plan request."""

    SUCCESS = "SUCCESS"                  # a plan, verified where the caller verifies
    INVALID_REQUEST = "INVALID_REQUEST"  # a field is wrong (the message names it)
    INFEASIBLE = "INFEASIBLE"            # a bound, duration or robust set no plan can meet
    NOT_CONVERGED = "NOT_CONVERGED"      # the solve failed within its work limits
    NOT_VERIFIED = "NOT_VERIFIED"        # re-simulated, the plan failed the gate
    TIME_LIMIT = "TIME_LIMIT"            # out of time: unknown whether a plan exists
    BUSY = "BUSY"                        # the planner cannot take it now: ask again
    INTERNAL_ERROR = "INTERNAL_ERROR"    # an unexpected error in the planner

    def __str__(self) -> str:
        return self.value

    __format__ = str.__format__


SUCCESS = Status.SUCCESS
INVALID_REQUEST = Status.INVALID_REQUEST
INFEASIBLE = Status.INFEASIBLE
NOT_CONVERGED = Status.NOT_CONVERGED
NOT_VERIFIED = Status.NOT_VERIFIED
TIME_LIMIT = Status.TIME_LIMIT
BUSY = Status.BUSY
INTERNAL_ERROR = Status.INTERNAL_ERROR

# PlanMotion.error_code of each status (the .srv's constants; FollowJointTrajectory's
# style: 0 success, negative failures)
ERROR_CODES = {SUCCESS: 0, INVALID_REQUEST: -1, INFEASIBLE: -2, NOT_CONVERGED: -3,
               NOT_VERIFIED: -4, TIME_LIMIT: -5, BUSY: -6, INTERNAL_ERROR: -7}


def error_code(status) -> int:
    """The PlanMotion.error_code of ``status`` (a Status or its name); an unknown or
    empty status is INTERNAL_ERROR's."""
    try:
        return ERROR_CODES[Status(str(status))]
    except ValueError:
        return ERROR_CODES[INTERNAL_ERROR]
