"""Why a plant refuses a trajectory, as a machine-readable code.

Every refusal a drive makes (``trajectory.checks``, ``simulation.plant_simulator``, the
plant node) raises ``Refusal``, an ``InputError`` whose ``code`` is one of the names below.
They mirror the constants of ``robust_traj_interfaces/msg/MoveSummary`` (the node maps a
name to the constant of the same name), so a client tells the reasons apart without
parsing the message.  An ``InputError`` without a code counts as ``INVALID``.
"""
from __future__ import annotations

from ..errors import InputError

INVALID = "INVALID"  # malformed: sizes, non-finite values, times, too many points
WRONG_PLANT = "WRONG_PLANT"  # for another joint, or a plan made for another plant
START_MISMATCH = "START_MISMATCH"  # the first point is not where (or as) the plant will be
NOT_AT_REST = "NOT_AT_REST"  # the last point is not at rest
INCONSISTENT = "INCONSISTENT"  # positions, velocities, accelerations contradict each other
LIMIT = "LIMIT"  # a point, or the reference between points, beyond a limit
LATE = "LATE"  # a replacement whose switch time the plant has passed
NOT_JOINING = "NOT_JOINING"  # a replacement that does not join the running move
QUEUE_FULL = "QUEUE_FULL"  # queue_size moves are waiting already
FAILED = "FAILED"  # the plant's simulation stopped

CODES = (INVALID, WRONG_PLANT, START_MISMATCH, NOT_AT_REST, INCONSISTENT, LIMIT, LATE,
         NOT_JOINING, QUEUE_FULL, FAILED)


class Refusal(InputError):
    """A trajectory a plant will not execute: ``code`` (one of ``CODES``) says why in a
    word, the message in a sentence."""

    def __init__(self, code: str, message: str, field: str = "trajectory"):
        if code not in CODES:
            raise ValueError(f"unknown refusal code {code!r}")
        self.code = code
        super().__init__(field, message)


def code_of(exc: BaseException) -> str:
    """The refusal code of ``exc`` (``INVALID`` for an error without one)."""
    return getattr(exc, "code", INVALID) if isinstance(exc, InputError) else INVALID
