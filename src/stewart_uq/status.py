"""Per-sample status codes, one vocabulary for the kernels, kinematics, simulations and studies.

Every batched computation returns a status per sample: 0 is success, anything else says why the sample has no
result (its outputs are NaN).  The compiled kernels use the integer values of :class:`Status`.
"""

from __future__ import annotations

from enum import IntEnum
from typing import ClassVar, SupportsInt

__all__ = ["Status"]


class Status(IntEnum):
    """Why a sample has (or has no) result.

    The codes (members, with their values):

    - ``OK`` (0): finished.
    - ``NOT_CONVERGED`` (1), alias ``KINEMATICS_FAILURE``: the forward kinematics (Newton) did not converge, no
      pose has the measured leg lengths.
    - ``SINGULAR`` (2): a singular Jacobian or mass matrix on the way.
    - ``DIVERGED`` (3): the joint error exceeded the divergence threshold, or the state became non-finite.
    - ``INVALID`` (4), alias ``INVALID_PARAMETERS``: the sample is not a valid robot (a parameter outside its
      range) or the input is not finite.
    - ``UNRESOLVED`` (5): the time step does not resolve the motion or the loop (:mod:`stewart_uq.resolution`),
      the numbers are not trusted.
    """

    OK = 0
    NOT_CONVERGED = 1
    SINGULAR = 2
    DIVERGED = 3
    INVALID = 4
    UNRESOLVED = 5
    KINEMATICS_FAILURE = 1
    INVALID_PARAMETERS = 4

    names: ClassVar[dict[int, str]]  # set below: an attribute, not a member

    @property
    def message(self) -> str:
        """The status as a short text (``"diverged"``)."""
        return Status.names[int(self)]

    @classmethod
    def meaning(cls) -> str:
        """Every code with its text, ``"0 ok, 1 kinematics failure, ..."`` (for file attributes)."""
        return ", ".join(f"{code} {text}" for code, text in cls.names.items())

    @classmethod
    def text(cls, code: SupportsInt) -> str:
        """The text of a code, also of an unknown one (``"status 9"``)."""
        return cls.names.get(int(code), f"status {int(code)}")


#: The text of each code (``Status.names[3] == "diverged"``).
Status.names = {
    0: "ok",
    1: "kinematics failure",
    2: "singular",
    3: "diverged",
    4: "invalid parameters",
    5: "time step does not resolve the motion",
}
