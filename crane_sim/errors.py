"""Exception hierarchy: every error a user can cause is a :class:`CraneSimError`.

The CLI prints these as one clear message (no traceback) and exits non-zero; anything else is a bug.
"""


class CraneSimError(Exception):
    """Base class of all user-facing crane_sim errors."""


class ScenarioError(CraneSimError, ValueError):
    """The scenario file is malformed or holds a key or value that is not allowed."""


class InfeasibleMotionError(CraneSimError):
    """The crane cannot follow the prescribed load path (slack rope, out of reach, singular, ...).

    Attributes:
        time: the time [s] at which the motion became infeasible.
    """

    def __init__(self, message: str, time: float | None = None) -> None:
        super().__init__(message)
        self.time = time


class SolverError(CraneSimError):
    """Newton did not converge; the message names the time, the residual and the failing equations."""

    def __init__(self, message: str, time: float | None = None) -> None:
        super().__init__(message)
        self.time = time


class LimitViolationError(CraneSimError):
    """A motion exceeded a limit of the scenario's [limits] table (or a URDF default)."""
