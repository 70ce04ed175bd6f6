"""neuroadaptive: multirate neural-adaptive control with hashed CMAC networks.

A Rust core (CMAC hashing and weight updates, RK4 robot plants, the 2 kHz closed loop)
reproducing Richert, Masaud and Macnab, "Discrete-time weight updates in neural-adaptive
control", with a thin Python layer for experiments.
"""

from neuroadaptive import bench, calibration, fastloop, paper, stability
from neuroadaptive._core import (
    UPDATE_RULES,
    Cmac,
    Encoder,
    FlexibleJointArm,
    Learner,
    MultirateController,
    RigidArm,
    Simulation,
    VelocityFilter,
    __version__,
    saturate,
)
from neuroadaptive.experiment import (
    ROBUST_MODIFICATIONS,
    ExperimentConfig,
    Result,
    run,
    run_many,
)
from neuroadaptive.sweep import SweepTable, sweep, tradeoff_figure, trials_to_converge

__all__ = [
    "ROBUST_MODIFICATIONS",
    "UPDATE_RULES",
    "Cmac",
    "Encoder",
    "ExperimentConfig",
    "FlexibleJointArm",
    "Learner",
    "MultirateController",
    "Result",
    "RigidArm",
    "Simulation",
    "SweepTable",
    "VelocityFilter",
    "__version__",
    "bench",
    "calibration",
    "fastloop",
    "paper",
    "run",
    "run_many",
    "saturate",
    "stability",
    "sweep",
    "tradeoff_figure",
    "trials_to_converge",
]
