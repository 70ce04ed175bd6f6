"""Type stubs for the compiled extension `neuroadaptive._core` (checked by mypy.stubtest)."""

import os
from collections.abc import Sequence
from typing import final

import numpy as np
import numpy.typing as npt

# The extension exports every class and function it registers (pyo3 fills __all__).
__all__ = [
    "__version__",
    "Cmac",
    "Learner",
    "EnvBatch",
    "ENV_ACTIONS",
    "UPDATE_RULES",
    "ROBUST_MODIFICATIONS",
    "FlexibleJointArm",
    "RigidArm",
    "VelocityFilter",
    "Encoder",
    "saturate",
    "Simulation",
    "MultirateController",
    "checkpoint_meta",
    "FAULT_POLICIES",
    "stability_discretize",
    "stability_discretize_global_inertia",
    "stability_lyapunov",
    "stability_extremes",
    "stability_ultimate_bounds",
    "BenchSizing",
    "bench_largest_layers",
    "bench_budget_ns",
    "bench_memory_for",
    "bench_cycle_ns",
    "bench_gather_ns",
]
__version__: str

# --- cmac (rust/py/cmac.rs) ---

UPDATE_RULES: list[str]
ROBUST_MODIFICATIONS: list[str]

@final
class Cmac:
    """A hashed binary CMAC (section 4.4)."""

    def __new__(
        cls,
        lower: npt.ArrayLike,
        upper: npt.ArrayLike,
        outputs: int = 6,
        layers: int = 400,
        quantization: int = 10,
        memory: int = 40000,
        norm: float = 0.1,
        seed: int = 0,
    ) -> Cmac: ...
    def active(self, x: npt.ArrayLike) -> npt.NDArray[np.int64]: ...
    def collisions(self, x: npt.ArrayLike) -> int: ...
    def output(
        self, x: npt.ArrayLike, out: npt.NDArray[np.float64] | None = None
    ) -> npt.NDArray[np.float64]: ...
    def output_batch(self, x: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def delta_update(
        self,
        x: npt.ArrayLike | None,
        zeta: npt.ArrayLike,
        gamma: float,
        nu: float,
        learn: npt.ArrayLike | None = None,
        *,
        robust: str | Sequence[str] | None = None,
        deadzone: float = 0.0,
        w_max: float = 0.0,
        smoothing: float = 0.0,
        epsilon: float = 0.0,
        saturation: npt.ArrayLike | None = None,
    ) -> None: ...
    @property
    def weights(self) -> npt.NDArray[np.float64]: ...
    @weights.setter
    def weights(self, value: npt.ArrayLike) -> None: ...
    def clear_weights(self) -> None: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    @staticmethod
    def load(path: str | os.PathLike[str]) -> Cmac: ...
    def reset_clamp_counts(self) -> None: ...
    @property
    def clamp_count(self) -> int: ...
    @property
    def clamp_counts(self) -> npt.NDArray[np.uint64]: ...
    @property
    def max_abs_weight(self) -> float: ...
    @property
    def inputs(self) -> int: ...
    @property
    def outputs(self) -> int: ...
    @property
    def layers(self) -> int: ...
    @property
    def quantization(self) -> int: ...
    @property
    def memory(self) -> int: ...
    @property
    def norm(self) -> float: ...
    @property
    def seed(self) -> int: ...
    @property
    def lower(self) -> npt.NDArray[np.float64]: ...
    @property
    def upper(self) -> npt.NDArray[np.float64]: ...
    @property
    def displacement(self) -> npt.NDArray[np.uint64]: ...
    @property
    def offsets(self) -> npt.NDArray[np.float64]: ...
    @property
    def basis_value(self) -> float: ...

@final
class Learner:
    """A weight-update rule applied to one Cmac, keeping past integrand samples."""

    def __new__(
        cls,
        rule: str,
        cmac: Cmac,
        *,
        robust: str | Sequence[str] | None = None,
        deadzone: float = 0.0,
        w_max: float = 0.0,
        smoothing: float = 0.0,
        epsilon: float = 0.0,
    ) -> Learner: ...
    def update(
        self,
        x: npt.ArrayLike,
        zeta: npt.ArrayLike,
        gamma: float,
        nu: float,
        h: float,
        learn: npt.ArrayLike | None = None,
        *,
        saturation: npt.ArrayLike | None = None,
        magnitude: npt.ArrayLike | None = None,
    ) -> None: ...
    def reset(self) -> None: ...
    @property
    def rule(self) -> str: ...
    @property
    def robust(self) -> str | tuple[str, ...]: ...
    @property
    def samples(self) -> int: ...
    @property
    def cmac(self) -> Cmac: ...

# --- plant and sensors (rust/py/plant.rs) ---

from typing import final  # noqa: E402

_Pair = float | tuple[float, float] | list[float] | npt.ArrayLike
_Jacobians = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]

@final
class FlexibleJointArm:
    """Two-link flexible-joint arm, eqs. (51)-(52); state theta, theta', phi, phi' (8,)."""

    @staticmethod
    def paper(
        payload: float = 0.54,
        *,
        payload_distance: float = 0.175,
        payload_inertia: float = 0.0,
        stiffness: _Pair | None = None,
        rotor_inertia: _Pair | None = None,
        rotor_viscous: _Pair | None = None,
        rotor_coulomb: _Pair | None = None,
        coulomb_width: float = 0.05,
        rotor_static: _Pair | None = None,
        stribeck_velocity: float = 0.02,
        link_viscous: _Pair | None = None,
        spring_damping: _Pair | None = None,
        link_length: _Pair | None = None,
        link_com: _Pair | None = None,
        link_mass: _Pair | None = None,
        link_inertia: _Pair | None = None,
    ) -> FlexibleJointArm: ...
    def mass_matrix(self, theta2: float) -> npt.NDArray[np.float64]: ...
    def natural_frequencies(
        self, theta2: float = 0.0, locked_rotors: bool = True
    ) -> npt.NDArray[np.float64]: ...
    def derivative(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def linearize(self, x: npt.ArrayLike, u: npt.ArrayLike) -> _Jacobians: ...
    def energy(self, x: npt.ArrayLike) -> float: ...
    def simulate(
        self, x0: npt.ArrayLike, torque: npt.ArrayLike, dt: float
    ) -> npt.NDArray[np.float64]: ...
    def p_loop(
        self,
        joint: int,
        kp: float,
        *,
        deflection: float = 0.1,
        duration: float = 12.0,
        dt: float = ...,
        other: str = "held",
        hold_stiffness: float = 1000.0,
        pid: str = "tuned",
        u_max: float = ...,
        encoders: bool = False,
        loop_delay: int = 0,
        amplifier_hz: float = 0.0,
        torque_gain: _Pair | None = None,
        filter: tuple[float, float] = ...,
    ) -> npt.NDArray[np.float64]: ...
    @property
    def payload(self) -> float: ...
    @property
    def payload_distance(self) -> float: ...
    @property
    def payload_inertia(self) -> float: ...
    @property
    def stiffness(self) -> tuple[float, float]: ...
    @property
    def rotor_inertia(self) -> tuple[float, float]: ...
    @property
    def rotor_viscous(self) -> tuple[float, float]: ...
    @property
    def rotor_coulomb(self) -> tuple[float, float]: ...
    @property
    def coulomb_width(self) -> float: ...
    @property
    def rotor_static(self) -> tuple[float, float]: ...
    @property
    def stribeck_velocity(self) -> float: ...
    @property
    def link_viscous(self) -> tuple[float, float]: ...
    @property
    def spring_damping(self) -> tuple[float, float]: ...
    @property
    def link_length(self) -> tuple[float, float]: ...
    @property
    def link_com(self) -> tuple[float, float]: ...
    @property
    def link_mass(self) -> tuple[float, float]: ...
    @property
    def link_inertia(self) -> tuple[float, float]: ...

@final
class RigidArm:
    """Two-link rigid arm, eq. (1); state theta, theta' (4,)."""

    @staticmethod
    def paper(
        payload: float = 0.54,
        *,
        payload_distance: float = 0.175,
        payload_inertia: float = 0.0,
        rotor_inertia: _Pair | None = None,
        rotor_viscous: _Pair | None = None,
        rotor_coulomb: _Pair | None = None,
        coulomb_width: float = 0.05,
        rotor_static: _Pair | None = None,
        stribeck_velocity: float = 0.02,
        link_viscous: _Pair | None = None,
        link_length: _Pair | None = None,
        link_com: _Pair | None = None,
        link_mass: _Pair | None = None,
        link_inertia: _Pair | None = None,
    ) -> RigidArm: ...
    def mass_matrix(self, theta2: float) -> npt.NDArray[np.float64]: ...
    def derivative(self, x: npt.ArrayLike, u: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def linearize(self, x: npt.ArrayLike, u: npt.ArrayLike) -> _Jacobians: ...
    def energy(self, x: npt.ArrayLike) -> float: ...
    def simulate(
        self, x0: npt.ArrayLike, torque: npt.ArrayLike, dt: float
    ) -> npt.NDArray[np.float64]: ...
    @property
    def payload(self) -> float: ...
    @property
    def payload_distance(self) -> float: ...
    @property
    def payload_inertia(self) -> float: ...
    @property
    def rotor_inertia(self) -> tuple[float, float]: ...
    @property
    def rotor_viscous(self) -> tuple[float, float]: ...
    @property
    def rotor_coulomb(self) -> tuple[float, float]: ...
    @property
    def coulomb_width(self) -> float: ...
    @property
    def rotor_static(self) -> tuple[float, float]: ...
    @property
    def stribeck_velocity(self) -> float: ...
    @property
    def link_viscous(self) -> tuple[float, float]: ...
    @property
    def link_length(self) -> tuple[float, float]: ...
    @property
    def link_com(self) -> tuple[float, float]: ...
    @property
    def link_mass(self) -> tuple[float, float]: ...
    @property
    def link_inertia(self) -> tuple[float, float]: ...

@final
class VelocityFilter:
    """Section 4.1's second-order velocity filter, Tustin-discretised, one channel."""

    def __new__(
        cls, omega_f: float = ..., zeta: float = ..., dt: float = ...
    ) -> VelocityFilter: ...
    def reset(self, x0: float = 0.0) -> None: ...
    def update(self, x: float) -> float: ...
    def filter(self, x: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    @property
    def coefficients(self) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def frequency_response(self, freq_hz: float) -> complex: ...
    @property
    def omega_f(self) -> float: ...
    @property
    def zeta(self) -> float: ...
    @property
    def dt(self) -> float: ...

@final
class Encoder:
    """An encoder quantising angles to counts ("nearest", "floor" or "off")."""

    def __new__(cls, counts_per_rev: float = ..., mode: str = "nearest") -> Encoder: ...
    @staticmethod
    def paper_link() -> Encoder: ...
    @staticmethod
    def paper_rotor(joint: int) -> Encoder: ...
    def quantize(self, angle: npt.ArrayLike) -> float | npt.NDArray[np.float64]: ...
    @property
    def counts_per_rev(self) -> float: ...
    @property
    def resolution(self) -> float: ...
    @property
    def mode(self) -> str: ...

def saturate(u: npt.ArrayLike, u_max: float = ...) -> float | npt.NDArray[np.float64]: ...

# --- control and simulation (rust/py/sim.rs, rust/py/config.rs) ---

@final
class Simulation:
    """A closed-loop run advancing one trial per `run_trial` call (GIL released)."""

    def __new__(cls, arm: FlexibleJointArm | RigidArm, config: dict[str, object]) -> Simulation: ...
    def run_trial(
        self, trace_every: int = 0
    ) -> tuple[dict[str, object] | None, dict[str, npt.NDArray[np.float64]] | None] | None: ...
    def diverged(self) -> tuple[float, int, str] | None: ...
    @property
    def trials(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def state(self) -> npt.NDArray[np.float64]: ...
    def set_state(self, x: npt.NDArray[np.float64]) -> None: ...
    @property
    def weights(self) -> npt.NDArray[np.float64] | None: ...
    @weights.setter
    def weights(self, w: npt.NDArray[np.float64]) -> None: ...
    @property
    def faults(self) -> dict[str, int]: ...
    @property
    def injected(self) -> dict[str, int]: ...
    def save(self, path: str | os.PathLike[str], meta: bytes | None = None) -> None: ...
    def load(self, path: str | os.PathLike[str]) -> bytes: ...

_EnvPlant = tuple[FlexibleJointArm | RigidArm, dict[str, object]]

@final
class EnvBatch:
    """N closed loops stepped together at an agent's rate (GIL released), NEXT_STEP reset."""

    def __new__(
        cls,
        plants: list[_EnvPlant],
        action: str,
        agent_steps: int,
        torque_penalty: float = 0.0,
        threads: int = 1,
    ) -> EnvBatch: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def inputs(self) -> int: ...
    @property
    def agent_steps(self) -> int: ...
    @property
    def episode_steps(self) -> int: ...
    def set_config(self, index: int, plant: _EnvPlant) -> None: ...
    def reset(self, index: int) -> npt.NDArray[np.float32]: ...
    def step(
        self,
        actions: npt.NDArray[np.float32],
        obs: npt.NDArray[np.float32],
        values: npt.NDArray[np.float64],
        flags: npt.NDArray[np.bool_],
    ) -> None: ...

ENV_ACTIONS: list[str]

def checkpoint_meta(path: str | os.PathLike[str]) -> bytes: ...

FAULT_POLICIES: list[str]

@final
class MultirateController:
    """The multirate neural-adaptive controller (eq. 20); `step` once per fast period."""

    def __new__(
        cls,
        config: dict[str, object],
        *,
        on_fault: str | None = None,
        max_hold: int | None = None,
        max_jump: float | None = None,
    ) -> MultirateController: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    def load(self, path: str | os.PathLike[str]) -> None: ...
    @property
    def faults(self) -> dict[str, int]: ...
    @property
    def on_fault(self) -> str: ...
    def step(self, t: float, measurement: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    @property
    def network_outputs(self) -> npt.NDArray[np.float64]: ...
    @property
    def steps(self) -> int: ...
    @property
    def sampled(self) -> bool: ...
    @property
    def weights(self) -> npt.NDArray[np.float64] | None: ...
    @weights.setter
    def weights(self, w: npt.NDArray[np.float64]) -> None: ...
    def reset(self) -> None: ...



# --- stability (rust/py/stability.rs) ---

from typing import Any  # noqa: E402

_Gains = float | list[float] | None

def stability_discretize(
    arm: FlexibleJointArm,
    frequency_hz: float,
    theta2: float = 0.0,
    case: str = "identical",
    gains: _Gains = None,
) -> dict[str, Any]: ...
def stability_discretize_global_inertia(
    cal_m: npt.NDArray[np.float64], frequency_hz: float, gains: _Gains = None
) -> dict[str, Any]: ...
def stability_lyapunov(
    arm: FlexibleJointArm,
    frequency_hz: float,
    theta2: float = 0.0,
    case: str = "identical",
    gains: _Gains = None,
    gamma: float = 0.2,
    nu: float = 2.0,
    phi_norm: float = 0.1,
) -> dict[str, Any]: ...
def stability_extremes(
    arm: FlexibleJointArm,
    frequency_hz: float,
    theta2: list[float] | None = None,
    points: int = ...,
    case: str = "identical",
    gains: _Gains = None,
    gamma: float = 0.2,
    nu: float = 2.0,
    phi_norm: float = 0.1,
) -> dict[str, float]: ...
def stability_ultimate_bounds(
    arm: FlexibleJointArm,
    frequency_hz: float,
    w_norm: float = 1.0,
    d_max: float = 0.0,
    theta2: list[float] | None = None,
    points: int = ...,
    case: str = "identical",
    gains: _Gains = None,
    gamma: float = 0.2,
    nu: float = 2.0,
    phi_norm: float = 0.1,
) -> dict[str, Any] | None: ...

# --- bench (rust/py/bench.rs) ---

@final
class BenchSizing:
    """Measured median CMAC cycle times at doubling sizes, extended on demand."""

    def __new__(cls) -> BenchSizing: ...
    def extend(self, budget_ns: float, batches: int = 7, batch_ns: float = 2e6) -> int: ...
    def largest_layers(self, budget_ns: float) -> int | None: ...
    @property
    def sizes(self) -> list[int]: ...
    @property
    def cycle_ns(self) -> list[float]: ...
    @property
    def measurements(self) -> int: ...
    @property
    def capped(self) -> bool: ...

def bench_largest_layers(
    sizes: list[int], cycle_ns: list[float], budget_ns: float
) -> int | None: ...
def bench_budget_ns(period_s: float, fraction: float) -> float: ...
def bench_memory_for(layers: int) -> int: ...
def bench_cycle_ns(
    layers: int,
    memory: int | None = None,
    rule: str = "delta",
    batches: int = 7,
    batch_ns: float = 2e6,
) -> float: ...
def bench_gather_ns(
    layers: int, memory: int | None = None, batches: int = 7, batch_ns: float = 2e6
) -> float: ...
