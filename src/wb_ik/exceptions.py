"""Exceptions raised by wb_ik; each carries the data that explains it."""

from __future__ import annotations


class IkError(Exception):
    """The whole-body IK cannot do what it was asked.

    Attributes:
        reason: Machine-readable kind (``unreachable_contact``,
            ``unreachable_com``, ``qp_failed``, ``bad_input``).
        residual: Size of the unmet error [m or rad], or None.
    """

    def __init__(self, reason: str, message: str, residual: float | None = None) -> None:
        super().__init__(f"[{reason}] {message}")
        self.reason = reason
        self.residual = residual
