"""Generic solvers: they see energies, gradients and linear solves, never meshes."""

from .newton import (  # noqa: F401
    NewtonOptions,
    NewtonProblem,
    NewtonState,
    NewtonStatus,
    newton_init,
    newton_solve,
    newton_step,
    newton_terminate,
    status_message,
)

__all__ = ["NewtonOptions", "NewtonProblem", "NewtonState", "NewtonStatus", "newton_init",
           "newton_solve", "newton_step", "newton_terminate", "status_message"]
