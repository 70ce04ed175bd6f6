"""neuroadaptive: multirate neural-adaptive control with hashed CMAC networks."""

from neuroadaptive._core import UPDATE_RULES, Cmac, Learner, __version__

__all__ = ["UPDATE_RULES", "Cmac", "Learner", "__version__"]
