"""neuroadaptive: multirate neural-adaptive control with hashed CMAC networks."""

from neuroadaptive._core import (
    Encoder,
    FlexibleJointArm,
    RigidArm,
    VelocityFilter,
    __version__,
    saturate,
)

__all__ = [
    "Encoder",
    "FlexibleJointArm",
    "RigidArm",
    "VelocityFilter",
    "__version__",
    "saturate",
]
