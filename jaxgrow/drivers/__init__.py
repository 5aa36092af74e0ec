"""Path drivers over the tube's physics: results and status (:mod:`.path`), load-step
strategies (:mod:`.strategy`), the predictor (:mod:`.predictor`), load stepping
(:mod:`.grow`), arc-length continuation (:mod:`.follow`) and the snap relaxation
(:mod:`.relax`). Drivers see a tube only through its public methods."""

from .path import GrowthPath, PathStatus, SolveFailed  # noqa: F401
from .relax import RelaxOptions  # noqa: F401
from .strategy import ContactSteps, SnapOptions, StepMemory, WallSteps  # noqa: F401

__all__ = ["GrowthPath", "PathStatus", "SolveFailed", "RelaxOptions", "ContactSteps",
           "SnapOptions", "StepMemory", "WallSteps"]
