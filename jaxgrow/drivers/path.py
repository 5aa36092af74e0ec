"""What a path driver returns: the accepted states (:class:`GrowthPath`), how the path ended
(:class:`PathStatus`, whose members carry their messages) and the exception raised with
``throw=True`` (:class:`SolveFailed`)."""

from __future__ import annotations

import dataclasses
import enum

__all__ = ["PathStatus", "GrowthPath", "SolveFailed", "StartRecord"]


class PathStatus(enum.StrEnum):
    """How a path ended. Members compare equal to their value ("converged", ...), and each
    carries a ``message`` saying what it means and what to try."""

    RUNNING = "running", "the path is still being computed"
    CONVERGED = "converged", "the path reached its end point (g_max)"
    STOPPED = "stopped", ("a stop rule ended the path (an event, max_steps, or the caller's "
                          "stop callback): see the path's message")
    FAILED = "failed", ("a load step could not be solved even with the smallest increment: "
                        "try a finer mesh, a smaller dg, or self-contact if surfaces touch")

    def __new__(cls, value, message):
        obj = str.__new__(cls, value)
        obj._value_ = value
        obj.message = message
        return obj


class SolveFailed(RuntimeError):
    """Raised when a growth path cannot continue; ``.path`` holds what was accepted so far."""

    def __init__(self, message, path=None):
        super().__init__(message)
        self.path = path


@dataclasses.dataclass
class GrowthPath:
    """Accepted states of a growth path (NumPy), one entry per accepted step.

    ``u`` holds the (N, 2) displacement of every accepted state; the other lists are
    per-step scalars (see :func:`jaxgrow.tube.observables.observables`). ``status`` is a
    :class:`PathStatus`; ``message`` says what ended the path in this case.
    """

    g: list = dataclasses.field(default_factory=list)
    u: list = dataclasses.field(default_factory=list)
    inner_radius: list = dataclasses.field(default_factory=list)
    outer_radius: list = dataclasses.field(default_factory=list)
    inner_radius_theory: list = dataclasses.field(default_factory=list)
    min_J: list = dataclasses.field(default_factory=list)
    min_Je: list = dataclasses.field(default_factory=list)
    max_Je: list = dataclasses.field(default_factory=list)
    min_wall_gap: list = dataclasses.field(default_factory=list)
    newton_iterations: list = dataclasses.field(default_factory=list)
    residual: list = dataclasses.field(default_factory=list)
    backtracks: list = dataclasses.field(default_factory=list)
    projected: list = dataclasses.field(default_factory=list)
    extra: dict = dataclasses.field(default_factory=dict)
    folds: list = dataclasses.field(default_factory=list)
    critical_modes: list = dataclasses.field(default_factory=list)  # (N, 2) per fold/bifurcation
    fold_states: list = dataclasses.field(default_factory=list)  # (N, 2) displacement per fold
    # changes of the Hessian's negative-eigenvalue count between consecutive accepted states
    # (where the linear solver reveals it: extra["hessian_negative"]), see record_state
    inertia_changes: list = dataclasses.field(default_factory=list)
    last_point: object = None  # the last accepted PathPoint of an arc-length run (to resume)
    cutbacks: int = 0
    status: PathStatus = PathStatus.RUNNING
    message: str = ""
    wall_time_s: float = 0.0

    def as_dict(self) -> dict:
        d = {k: v for k, v in dataclasses.asdict(self).items()
             if k not in ("u", "extra", "critical_modes", "fold_states", "last_point")}
        d["status"] = str(self.status)
        d.update(self.extra)
        return d

    def end(self, status: PathStatus, message: str, wall_time_s: float) -> "GrowthPath":
        """Set how the path ended; returns the path."""
        self.status, self.message, self.wall_time_s = PathStatus(status), message, wall_time_s
        return self


@dataclasses.dataclass
class StartRecord:
    """Iteration count and residual recorded for a resumed run's first point."""

    iteration: int
    residual: float
