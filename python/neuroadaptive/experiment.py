"""Closed-loop experiments: the configuration, the trial runner and its results.

`run(cfg, trials)` builds the plant and the `MultirateController` in the Rust core and runs
trial after trial there with the GIL released (one trajectory period per trial, state and
weights carried over). Python only loops over trials, for the progress bar (`_progress`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import Executor, Future, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from neuroadaptive import _core
from neuroadaptive._progress import Progress

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Names of the weight-update rules: eq. (36), and eq. (12) integrated over the period.
UPDATE_RULES = tuple(_core.UPDATE_RULES)
#: Names of the robust modifications of the weight update (`docs/paper.md#robust-weight-updates`).
ROBUST_MODIFICATIONS = tuple(_core.ROBUST_MODIFICATIONS)
#: Fast feedback laws.
CONTROLLERS = ("backstepping", "pid")
#: The arms (`ExperimentConfig.plant`).
ARMS = ("flexible", "rigid")
#: Table 2's PID presets.
PID_PRESETS = ("tuned", "pretuned")
#: What a faulty step does on hardware (the core's rust/control/faults.rs): raise, hold, zero.
FAULT_POLICIES = tuple(_core.FAULT_POLICIES)
#: Keys of `ExperimentConfig.faults` (simulated sensor faults) and their defaults.
FAULT_INJECTION: dict[str, float] = {"drop": 0.0, "glitch": 0.0, "late": 0.0,
                                     "glitch_deg": 90.0, "seed": 0}
#: Fields added after results and sweep ids were first written, with the value a file that
#: lacks them meant: `to_dict` leaves a field out while it holds that value and `from_dict`
#: fills it in, so every earlier file and sweep id stays valid and keeps its meaning even
#: where a default has changed since.
_LATER_FIELDS: dict[str, Any] = {
    "on_fault": "raise", "max_hold": 20, "max_jump_deg": 2.0, "faults": (),
    "rotor_static": (0.0, 0.0), "stribeck_velocity": 0.02, "spring_damping": (0.0, 0.0),
    "loop_delay": 0, "amplifier_hz": 0.0, "torque_gain": (1.0, 1.0),
    "norm_reading": "euclidean", "epsilon": 0.0,
}

#: The readings of section 4.4's "basis functions normalized such that ||phi|| <= 0.1"
#: (`ExperimentConfig.norm_reading`; docs/paper.md#d3-weight-update-scaling).
NORM_READINGS = ("euclidean", "per_cell")

Pair = tuple[float, float]

#: The `ExperimentConfig` fields that describe what the paper does not give of the robot (and
#: its drive): the fields a named plant (`neuroadaptive.paper.PLANTS`) sets, every one of them.
PLANT_FIELDS = ("payload_inertia", "rotor_viscous", "rotor_coulomb", "rotor_static",
                "stribeck_velocity", "coulomb_width", "spring_damping", "link_viscous",
                "loop_delay", "amplifier_hz", "torque_gain")

#: The payload's inertia about its centre (kg m^2), solved from section 4.1's 2.0 Hz second
#: locked-rotor frequency (`neuroadaptive.calibration.payload_inertia_from_frequency`); every
#: named plant shares it.
PAYLOAD_INERTIA = 0.026615722412651133

#: No friction, no spring damping, an ideal drive: the value of every plant field that a named
#: plant does not set otherwise.
BARE_PLANT: Mapping[str, Any] = MappingProxyType({"payload_inertia": PAYLOAD_INERTIA,
                              "rotor_viscous": (0.0, 0.0), "rotor_coulomb": (0.0, 0.0),
                              "rotor_static": (0.0, 0.0),
                              "stribeck_velocity": 0.02, "coulomb_width": 0.05,
                              "spring_damping": (0.0, 0.0), "link_viscous": (0.0, 0.0),
                              "loop_delay": 0, "amplifier_hz": 0.0,
                                               "torque_gain": (1.0, 1.0)})

#: The first calibration (`neuroadaptive.calibration.calibrate`): rotor viscous friction b
#: (N m s/rad) and Coulomb level F_c (N m, smooth F_c tanh(phi' / 0.05)), the same for both
#: rotors, fitted to Fig. 3's two RMS values (backstepping 5.0 deg, tuned PID 8.2 deg) subject
#: to the pretuned PID diverging, with a bound of 1 N m s/rad on b. It leaves large residuals
#: (1.47 deg against 5.0, 4.77 against 8.2) and misses Table 2's ultimate gains
#: (docs/paper.md#d5-rotor-friction-and-the-calibration). Reproduce with
#:     python -c "import neuroadaptive.calibration as c; print(c.calibrate(progress=True).values)"
CALIBRATED_PLANT: Mapping[str, Any] = MappingProxyType({
    **BARE_PLANT, "rotor_viscous": (0.0796875, 0.0796875),
    "rotor_coulomb": (0.0708984375, 0.0708984375)})

#: The twin: the plant identified against every measurement the paper reports of the robot
#: without the network (`neuroadaptive.identification`, docs/paper.md#d20-the-identification):
#: per-joint rotor friction (viscous b, N m s/rad; Coulomb F_c and static F_s levels, N m;
#: the rotors stick below F_s), a one-sample loop delay and the drives' torque gains (delivered
#: over commanded torque). It matches 12 of the 15 measurements within 15 %, all three of
#: Fig. 3 among them; Table 2's K_u,1 it cannot match together with Fig. 3's PIDs, nor P_u,2
#: with the payload together with section 4.1's 2.0 Hz. Found by
#:     neuroadaptive identify --structure "friction, stiction, drive and spring damping" \
#:         --exclude Ku1 --screen 1024 --samples 64 --starts 3 --evaluations 120 --out DIR
#: (the spring damping came out at its lower bound, 1e-4 N m s/rad, and is left out; the
#: values are rounded to three digits, which keeps the same 12).
IDENTIFIED_PLANT: Mapping[str, Any] = MappingProxyType({
    **BARE_PLANT, "rotor_viscous": (0.319, 0.658), "rotor_coulomb": (0.00193, 0.237),
    "rotor_static": (0.0849, 0.237), "coulomb_width": 0.015, "loop_delay": 1,
    "torque_gain": (0.729, 0.662)})

#: The plant that `ExperimentConfig`'s defaults describe.
DEFAULT_PLANT: Mapping[str, Any] = IDENTIFIED_PLANT


def _pair(name: str, value: float | Sequence[float]) -> Pair:
    """One value for both joints, or a pair; finite floats."""
    if isinstance(value, int | float):
        out = (float(value), float(value))
    else:
        vals = tuple(float(v) for v in value)
        if len(vals) != 2:
            raise ValueError(f"{name}: must be one value or a pair, got {value!r}")
        out = (vals[0], vals[1])
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return out


@dataclass(frozen=True)
class ExperimentConfig:
    """Every parameter of a closed-loop experiment (SI units unless the name says deg).

    Defaults are the paper's experiment 4 (Table 5: 50 Hz, delta rule, m = 400) with the
    constants of section 4.4 as stated, on the default plant (`DEFAULT_PLANT`: the parameters
    the paper does not give; `neuroadaptive.paper.PLANTS` names every plant). Make variants
    with `cfg.replace(**changes)`.
    """

    # --- the network (section 4.4, Table 5) ---
    frequency_hz: float = 50.0  # network rate; its period must be a whole number of fast steps
    layers: int | str = 400  # CMAC layers m; "fit" sizes it to this machine (bench.py)
    update: str = "delta"  # one of UPDATE_RULES
    gamma: float = 0.2
    nu: float = 2.0
    learn: tuple[bool, ...] = (True,) * 6  # which outputs learn: mu_1k(2), mu_2k(2), u_k(2)
    # robust modification of the update (ROBUST_MODIFICATIONS): "sigma" is eq. (36)'s leakage
    # -nu w; "e_mod" -nu ||zeta|| w; "deadzone" no update while ||zeta|| < deadzone;
    # "projection" |w| <= w_max; "smoothing" neighbouring weights pulled together (gain);
    # "output_smoothing" the output's change between consecutive samples penalised (gain);
    # "normalized" rate gamma / (epsilon + ||phi||^2); "error_normalized" rate
    # gamma / (epsilon + ||zeta||); "credit" each cell's share by its visits; "anti_windup"
    # no update of an output while its joint's torque saturates and the update would deepen
    # the saturation; "learning_error_normalized" rate gamma / (epsilon + ||zeta_L||), the
    # norm over the outputs that learn; "output_error_normalized" output j's rate
    # gamma / (epsilon + |zeta_j|). A tuple of names composes them (`robust_names`); one name is
    # kept as a str
    robust: str | tuple[str, ...] = "sigma"
    deadzone: float = 0.0
    w_max: float = 0.0
    smoothing: float = 0.0
    epsilon: float = 0.0  # the normalisation's floor (the four normalised rates)
    network: bool = True  # False: mu_k = 0 (Fig. 3's backstepping baseline)
    quantization: int = 10
    memory: int = 40_000
    norm: float = 0.1  # ||phi|| of a full activation, read by norm_reading
    # how "||phi|| <= 0.1" (section 4.4) is read: "euclidean", the norm over the m active cells
    # (each cell's basis value norm / sqrt(m)); "per_cell", each active cell's value is norm
    norm_reading: str = "euclidean"
    seed: int = 0  # CMAC hash seed
    # --- the fast feedback (eqs. 56-58, 74-76, 77) ---
    controller: str = "backstepping"  # or "pid"
    pid: str = "tuned"  # Table 2 preset for controller="pid"
    lambda_: Pair = (1.0, 1.0)
    g1: Pair = (1.0, 1.0)
    g2: Pair = (1.0, 1.0)
    g3: Pair = (1.0, 1.0)
    stiffness_case: str = "identical"  # "identical" (eqs. 56-58) or "differing" (eqs. 74-76)
    fast_hz: float = 2000.0
    u_max: float = 1.0
    # --- sensors (section 4.1) ---
    encoders: bool = True  # quantise angles to the encoder counts (docs/paper.md#d15-encoders)
    ideal_velocities: bool = False  # True: exact velocities instead of the filter
    filter_omega_f: float = 25.0 * math.pi  # rad/s, the formula's value (text: 25 Hz)
    filter_zeta: float = 0.707
    # the network's own velocity filter's omega_f (rad/s, zeta as above), which its inputs and
    # its error zeta are computed from at each sample; None (the paper): the fast loop's filter
    network_filter_omega_f: float | None = None
    # the weight c of the link error z_1 in the error the torque outputs u_k learn from,
    # z_3 + c z_1 in place of eq. (36)'s z_3 (flexible arm); None (the paper): z_3 alone
    link_error: float | None = None
    # True: the update learns from the mean of the fast loop's errors zeta over the network
    # period ending at the sample (an anti-aliasing filter in front of the network's sampler);
    # False (the paper, eq. 36): zeta_k at the sample
    mean_error: bool = False
    # True: the error's size, for the modifications that measure one (the error-normalised
    # rates, e-modification, the deadzone), is the RMS of the fast loop's learning errors over
    # the network period ending at the sample, while the update learns along its error (with
    # mean_error: the mean); False: that error's own size
    rms_norm: bool = False
    # --- the plant (Table 1, section 4.1) ---
    # the arm: "flexible" or "rigid" (the rigid arm takes the same rotor friction at its joints
    # and the same drive, with the static level only as its Stribeck peak: no stick-slip)
    plant: str = "flexible"
    payload: float = 0.54
    payload_distance: float = 0.175
    # payload inertia about its centre; not given by the paper: solved from 2.0 Hz
    # (PAYLOAD_INERTIA); ignored when payload == 0 (no payload, no payload inertia)
    payload_inertia: float = DEFAULT_PLANT["payload_inertia"]
    stiffness: Pair = (4.0, 4.0)
    # rotor friction, not given by the paper (docs/paper.md#d5-rotor-friction-and-the-calibration):
    # the default plant's (DEFAULT_PLANT, one of neuroadaptive.paper.PLANTS)
    rotor_viscous: Pair = DEFAULT_PLANT["rotor_viscous"]
    rotor_coulomb: Pair = DEFAULT_PLANT["rotor_coulomb"]
    coulomb_width: float = DEFAULT_PLANT["coulomb_width"]  # rad/s, smooth Coulomb model's width
    # static (breakaway) rotor friction Fs >= F_c (N m; 0: none): the rotors stick below it
    # (rust/plant/flexible.rs), and the level falls from Fs to F_c within a few
    # stribeck_velocity (rad/s): F = (F_c + (Fs - F_c) exp(-(v/vs)^2)) tanh(v / coulomb_width)
    rotor_static: Pair = DEFAULT_PLANT["rotor_static"]
    stribeck_velocity: float = DEFAULT_PLANT["stribeck_velocity"]
    link_viscous: Pair = DEFAULT_PLANT["link_viscous"]
    # damping of the springs (N m s/rad) on phi' - theta', in parallel with the stiffness
    spring_damping: Pair = DEFAULT_PLANT["spring_damping"]
    # --- the drive between the controller's torque and the rotors (rust/plant/drive.rs) ---
    loop_delay: int = DEFAULT_PLANT["loop_delay"]  # fast samples from a measurement to its torque
    amplifier_hz: float = DEFAULT_PLANT["amplifier_hz"]  # current-loop bandwidth; 0: ideal
    torque_gain: Pair = DEFAULT_PLANT["torque_gain"]  # delivered / commanded torque per joint
    plant_substeps: int = 1
    # --- the trajectory (section 4.1) ---
    amplitude_deg: Pair = (23.0, 11.5)
    period_s: float = 20.0  # one trial is one period
    # --- divergence ---
    theta_max_deg: float = 180.0
    rms_max_deg: float = 90.0
    # --- faults (the policy: rust/control/faults.rs) ---
    on_fault: str = "raise"  # FAULT_POLICIES: what a faulty measurement does
    max_hold: int = 20  # "hold": fast steps the last torque is kept before it drops to zero
    max_jump_deg: float = 2.0  # an angle moving more than this in one fast step is a fault
    # simulated sensor faults, {key: value} of FAULT_INJECTION: rates per fast step of dropped
    # samples (NaN), encoder glitches (an angle off by glitch_deg) and late steps, and a seed
    faults: Any = ()
    # --- bookkeeping ---
    name: str = ""
    notes: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in ("lambda_", "g1", "g2", "g3", "stiffness", "rotor_viscous", "rotor_coulomb",
                     "rotor_static", "link_viscous", "spring_damping", "torque_gain",
                     "amplitude_deg"):
            object.__setattr__(self, name, _pair(name, getattr(self, name)))
        object.__setattr__(self, "learn", tuple(bool(v) for v in self.learn))
        object.__setattr__(self, "notes", tuple(self.notes))
        object.__setattr__(self, "faults", _fault_injection(self.faults))
        object.__setattr__(self, "robust", _robust(self.robust))
        _choice("on_fault", self.on_fault, FAULT_POLICIES)
        for name, hi in (("max_hold", None), ("loop_delay", 16)):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0 \
                    or (hi is not None and v > hi):
                raise ValueError(f"{name}: must be an int in [0, {hi or 'inf'}], got {v!r}")
        for name in ("rotor_viscous", "rotor_coulomb", "rotor_static", "link_viscous",
                     "spring_damping"):
            if min(getattr(self, name)) < 0:
                raise ValueError(f"{name}: must be >= 0, got {getattr(self, name)!r}")
        for i, (fs, fc) in enumerate(zip(self.rotor_static, self.rotor_coulomb, strict=True)):
            if fs and fs < fc:
                raise ValueError(f"rotor_static: must be 0 (none) or at least rotor_coulomb "
                                 f"= {fc} on joint {i + 1}, got {fs} (the default plant's "
                                 f"static level unless set: change both, or start from "
                                 f"paper.PLANTS['calibrated'], which has none)")
        if min(self.torque_gain) <= 0:
            raise ValueError(f"torque_gain: must be > 0, got {self.torque_gain!r}")
        _choice("update", self.update, UPDATE_RULES)
        _choice("norm_reading", self.norm_reading, NORM_READINGS)
        _choice("controller", self.controller, CONTROLLERS)
        _choice("plant", self.plant, ARMS)
        _choice("pid", self.pid, PID_PRESETS)
        _choice("stiffness_case", self.stiffness_case, ("identical", "differing"))
        if isinstance(self.layers, str):
            _choice("layers", self.layers, ("fit",))
        elif not isinstance(self.layers, int) or self.layers < 1:
            raise ValueError(f"layers: must be an int >= 1 or 'fit', got {self.layers!r}")
        for name in ("frequency_hz", "fast_hz", "period_s", "u_max", "norm", "theta_max_deg",
                     "rms_max_deg", "filter_omega_f", "filter_zeta", "coulomb_width",
                     "max_jump_deg", "stribeck_velocity"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be finite and > 0, got {v!r}")
        _optional("network_filter_omega_f", self.network_filter_omega_f, zero=False)
        _optional("link_error", self.link_error, zero=True)
        for name in ("mean_error", "rms_norm"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name}: must be a bool, got {getattr(self, name)!r}")
        if self.link_error is not None and self.plant != "flexible":
            raise ValueError(f"link_error: needs plant='flexible' (z_1 and z_3 are the flexible "
                             f"arm's errors), got plant={self.plant!r}")
        for name, needed in ROBUST_PARAMETERS.items():
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be finite and >= 0, got {v!r}")
            users = [m for m in self.robust_names if m in needed]
            if len(users) > 1:
                raise ValueError(f"robust: {' and '.join(map(repr, users))} share {name} and "
                                 f"do not compose")
            if users and v <= 0:
                raise ValueError(f"{name}: must be > 0 with robust={self.robust!r}, got {v!r}")
        for name in ("gamma", "nu", "payload", "payload_distance", "payload_inertia",
                     "amplifier_hz"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name}: must be finite and >= 0, got {v!r}")
        outputs = 6 if self.plant == "flexible" else 2
        if len(self.learn) != outputs:
            raise ValueError(f"learn: must have {outputs} entries for the {self.plant} arm, "
                             f"got {len(self.learn)}")
        ratio = self.fast_hz / self.frequency_hz
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(f"frequency_hz: the network period 1/{self.frequency_hz} s must be a "
                             f"whole multiple of the fast period 1/{self.fast_hz} s "
                             f"(ratio {ratio:g})")
        steps = self.fast_hz * self.period_s
        if abs(steps - round(steps)) > 1e-9 * steps:
            raise ValueError(f"period_s: must be a whole number of fast periods, got {steps:g}")

    def replace(self, **changes: Any) -> ExperimentConfig:
        """A copy with `changes` applied (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown ExperimentConfig field(s): {', '.join(sorted(unknown))}")
        return dataclasses.replace(self, **changes)

    def to_dict(self, full: bool = False) -> dict[str, Any]:
        """Plain JSON-able values of every field. Unless `full`, the fields added after files
        and sweep ids were first written are left out while they hold the value a file
        without them meant (`_LATER_FIELDS`), so every earlier file and sweep id stays valid;
        `full=True` gives every field (to read values from, not to write files with)."""
        out = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)
               if full or f.name not in _LATER_FIELDS
               or getattr(self, f.name) != _LATER_FIELDS[f.name]}
        if "faults" in out:
            out["faults"] = dict(self.faults)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentConfig:
        """The inverse of `to_dict`; unknown keys are an error. A dict with every field that
        files have always held (one that `to_dict` wrote, now or before the later fields
        existed) takes the value its file meant for each later field it lacks; any other dict
        takes the defaults for what it lacks."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown ExperimentConfig field(s): {', '.join(sorted(unknown))}")
        if names - set(_LATER_FIELDS) <= set(data):
            data = {**{k: v for k, v in _LATER_FIELDS.items() if k not in data}, **data}
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})

    @property
    def robust_names(self) -> tuple[str, ...]:
        """The robust modifications as a tuple of names (`("sigma",)` for plain sigma)."""
        return self.robust if isinstance(self.robust, tuple) else (self.robust,)

    @property
    def period_steps(self) -> int:
        """Fast steps per network period."""
        return round(self.fast_hz / self.frequency_hz)

    @property
    def trial_steps(self) -> int:
        """Fast steps per trial (one trajectory period)."""
        return round(self.fast_hz * self.period_s)

    def resolved_layers(self) -> int:
        """The layer count, sizing `layers="fit"` to this machine's measured CMAC cycle."""
        if isinstance(self.layers, int):
            return self.layers
        from neuroadaptive import bench  # measured only when asked

        return bench.largest_layers(1.0 / self.frequency_hz)

    def build_arm(self) -> _core.FlexibleJointArm | _core.RigidArm:
        """The plant of this configuration."""
        common = dict(
            payload=self.payload, payload_distance=self.payload_distance,
            payload_inertia=self.payload_inertia if self.payload > 0 else 0.0,
            rotor_viscous=self.rotor_viscous,
            rotor_coulomb=self.rotor_coulomb, coulomb_width=self.coulomb_width,
            rotor_static=self.rotor_static, stribeck_velocity=self.stribeck_velocity,
            link_viscous=self.link_viscous,
        )
        if self.plant == "rigid":
            return _core.RigidArm.paper(**common)
        return _core.FlexibleJointArm.paper(stiffness=self.stiffness,
                                            spring_damping=self.spring_damping, **common)

    def core_config(self) -> dict[str, Any]:
        """The flat parameter dict that `_core.Simulation` and `_core.MultirateController` take.

        With `layers="fit"` the memory grows with the fitted layers by the rule the sizing
        measured, max(memory, 100 m) cells (`neuroadaptive.bench.memory_for`)."""
        layers = self.resolved_layers()
        memory = self.memory
        if self.layers == "fit":
            from neuroadaptive import bench

            memory = max(memory, bench.memory_for(layers))
        return {
            "arm": self.plant,
            "stiffness_case": self.stiffness_case,
            "stiffness": self.stiffness,
            "fast_dt": 1.0 / self.fast_hz,
            "controller": self.controller,
            "pid": self.pid,
            "gains": (self.lambda_, self.g1, self.g2, self.g3),
            "network": self.network and self.controller == "backstepping",
            "layers": layers,
            "quantization": self.quantization,
            "memory": memory,
            "norm": self.norm if self.norm_reading == "euclidean"
            else self.norm * math.sqrt(layers),
            "seed": self.seed,
            "period_steps": self.period_steps,
            "update": self.update,
            "gamma": self.gamma,
            "nu": self.nu,
            "learn": list(self.learn),
            "robust": "+".join(self.robust_names),
            "deadzone": float(self.deadzone),
            "w_max": float(self.w_max),
            "smoothing": float(self.smoothing),
            "epsilon": float(self.epsilon),
            "amplitude": tuple(math.radians(a) for a in self.amplitude_deg),
            "period": self.period_s,
            "filter": (self.filter_omega_f, self.filter_zeta),
            "network_filter": self.network_filter_omega_f,
            "link_error": self.link_error,
            "mean_error": self.mean_error,
            "rms_norm": self.rms_norm,
            "u_max": self.u_max,
            "encoders": self.encoders,
            "ideal_velocities": self.ideal_velocities,
            "plant_substeps": self.plant_substeps,
            "trial_steps": self.trial_steps,
            "theta_max": math.radians(self.theta_max_deg),
            "rms_max": math.radians(self.rms_max_deg),
            "on_fault": self.on_fault,
            "max_hold": self.max_hold,
            "max_jump": math.radians(self.max_jump_deg),
            "faults": _core_faults(self.faults),
            "loop_delay": self.loop_delay,
            "amplifier_hz": float(self.amplifier_hz),
            "torque_gain": self.torque_gain,
        }


def _fault_injection(value: Any) -> tuple[tuple[str, float | int], ...]:
    """`faults` as a sorted tuple of every FAULT_INJECTION key, or () for none."""
    if value is None or (isinstance(value, tuple | list | dict) and not value):
        return ()
    try:
        given = dict(value)
    except (TypeError, ValueError):
        raise ValueError(f"faults: must be a dict of {', '.join(FAULT_INJECTION)}, "
                         f"got {value!r}") from None
    unknown = sorted(set(given) - set(FAULT_INJECTION))
    if unknown:
        raise ValueError(f"faults: unknown key(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(FAULT_INJECTION)}")
    spec = {**FAULT_INJECTION, **given}
    for key in ("drop", "glitch", "late"):
        v = spec[key]
        if not (isinstance(v, int | float) and 0 <= v <= 1):
            raise ValueError(f"faults: {key} must be a rate in [0, 1], got {v!r}")
    if spec["drop"] + spec["glitch"] + spec["late"] > 1:
        raise ValueError("faults: the rates drop + glitch + late must add up to at most 1")
    if not (isinstance(spec["glitch_deg"], int | float) and math.isfinite(spec["glitch_deg"])
            and spec["glitch_deg"] > 0):
        raise ValueError(f"faults: glitch_deg must be finite and > 0, got {spec['glitch_deg']!r}")
    if not isinstance(spec["seed"], int) or spec["seed"] < 0:
        raise ValueError(f"faults: seed must be an int >= 0, got {spec['seed']!r}")
    return tuple(sorted((k, float(v) if k != "seed" else int(v)) for k, v in spec.items()))


def _core_faults(faults: tuple[tuple[str, float | int], ...]) -> dict[str, Any] | None:
    if not faults:
        return None
    spec = dict(faults)
    return {"drop": spec["drop"], "glitch": spec["glitch"], "late": spec["late"],
            "glitch_size": math.radians(spec["glitch_deg"]), "seed": int(spec["seed"])}


#: The parameters of the robust modifications: name -> the modifications that use it (each
#: must be > 0 when one of them is chosen; two that share one do not compose).
ROBUST_PARAMETERS: dict[str, tuple[str, ...]] = {
    "deadzone": ("deadzone",), "w_max": ("projection",),
    "smoothing": ("smoothing", "output_smoothing"),
    "epsilon": ("normalized", "error_normalized", "learning_error_normalized",
                "output_error_normalized"),
}


def _robust(value: Any) -> str | tuple[str, ...]:
    """`robust` in its one spelling: a name, or a tuple of two or more names that compose, in
    ROBUST_MODIFICATIONS' order, without "sigma" (every modification's base law) or repeats;
    a sequence of one name is that name, so a one-name tuple is the same configuration. A str
    may join names with "+" (as the core's parameter dict and the command line's --set do)."""
    names = tuple(value.split("+")) if isinstance(value, str) else tuple(value) \
        if isinstance(value, tuple | list) else None
    if names is None or not all(isinstance(n, str) for n in names):
        raise ValueError(f"robust: must be a name or a tuple of names of "
                         f"{', '.join(map(repr, ROBUST_MODIFICATIONS))}, got {value!r}")
    for n in names:
        _choice("robust", n, ROBUST_MODIFICATIONS)
    kept = tuple(m for m in ROBUST_MODIFICATIONS if m in names and m != "sigma")
    return kept if len(kept) > 1 else kept[0] if kept else "sigma"


def _optional(name: str, value: object, *, zero: bool) -> None:
    """An optional number: None, or finite and > 0 (>= 0 with `zero`)."""
    if value is None:
        return
    if (isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value)
            or value < 0 or (value == 0 and not zero)):
        raise ValueError(f"{name}: must be None or finite and {'>=' if zero else '>'} 0, "
                         f"got {value!r}")


def _choice(name: str, value: object, allowed: Iterable[str]) -> None:
    allowed = tuple(allowed)
    if value not in allowed:
        raise ValueError(f"{name}: must be one of {', '.join(map(repr, allowed))}, got {value!r}")


def _plain(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


#: Per-trial fault counters on `Result.faults`: detected by the controller, then injected.
FAULT_COUNTERS = ("non_finite", "late", "jump", "held", "zeroed", "dropped", "glitches",
                  "skipped")

#: Per-trial metric names, as arrays on `Result`.
METRICS = ("rms_deg", "rms_joint_deg", "max_error_deg", "max_weight", "saturation",
           "clamps", "collisions")


@dataclass
class Result:
    """The outcome of `run`: per-trial metrics (numpy arrays, one entry per completed trial),
    the divergence if any, optional traces, and the configuration that produced them.

    RMS error: `sqrt(mean(e1^2 + e2^2))` over one trial's fast samples, in degrees
    (`rms_joint_deg` keeps both joints; the other reading of the paper is `rms_deg / sqrt 2`).
    """

    config: ExperimentConfig
    rms_deg: np.ndarray
    rms_joint_deg: np.ndarray
    max_error_deg: np.ndarray
    max_weight: np.ndarray
    saturation: np.ndarray
    clamps: np.ndarray
    collisions: np.ndarray
    diverged: bool = False
    diverged_at: tuple[float, int] | None = None
    divergence_reason: str = ""
    traces: dict[str, np.ndarray] | None = None
    trials_requested: int = 0
    layers: int = 0
    #: Per-trial fault counts (`FAULT_COUNTERS`): what the controller detected (non_finite,
    #: late, jump) and did (held, zeroed), and what the simulation injected.
    faults: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def fault_totals(self) -> dict[str, int]:
        """Every fault counter summed over the run."""
        return {k: int(np.sum(v)) for k, v in self.faults.items()}

    @property
    def trials(self) -> int:
        """Completed trials."""
        return int(self.rms_deg.size)

    @property
    def final_rms_deg(self) -> float | None:
        """The last completed trial's RMS error (deg), None if none completed."""
        return float(self.rms_deg[-1]) if self.rms_deg.size else None

    @property
    def best_rms_deg(self) -> float | None:
        """The lowest trial RMS error of the run (deg), None if no trial completed."""
        return float(np.min(self.rms_deg)) if self.rms_deg.size else None

    @property
    def best_trial(self) -> int | None:
        """The 1-based trial of `best_rms_deg` (the first if several tie)."""
        return int(np.argmin(self.rms_deg)) + 1 if self.rms_deg.size else None

    @property
    def drift(self) -> dict[str, float | int | None]:
        """Drift at a glance (`drift_summary` of the RMS and max |w| per trial)."""
        return drift_summary(self.rms_deg, self.max_weight)

    def head(self, trials: int) -> Result:
        """This run as if it had been asked for its first `trials` trials only: the same bits
        as `run(config, trials)` (a trial depends only on the trials before it), the metrics
        and traces of those trials, and a divergence only if it came within them. Lets one
        long run stand in for a shorter run of the same configuration."""
        if not isinstance(trials, int) or isinstance(trials, bool) or trials < 1:
            raise ValueError(f"trials: must be an int >= 1, got {trials!r}")
        if trials > self.trials_requested:
            raise ValueError(f"trials: this run was asked for {self.trials_requested} trials, "
                             f"not {trials}")
        within = self.diverged_at is not None and self.diverged_at[1] < trials
        traces = None
        if self.traces is not None:
            keep = self.traces["trial"] < trials
            traces = {k: v[keep] for k, v in self.traces.items()} if keep.any() else None
        return dataclasses.replace(
            self, **{k: getattr(self, k)[:trials] for k in METRICS},
            faults={k: v[:trials] for k, v in self.faults.items()}, traces=traces,
            trials_requested=trials, diverged=self.diverged and within,
            diverged_at=self.diverged_at if within else None,
            divergence_reason=self.divergence_reason if within else "")

    def plot(self, *, traces: bool = True) -> Figure:
        """RMS error and max |w| per trial, plus the traces when present (the angles against
        the desired ones, the torques); returns the matplotlib figure."""
        from neuroadaptive._result_plot import plot

        return plot(self, traces=traces)

    def summary(self) -> dict[str, Any]:
        """JSON-able metrics and configuration (traces excluded)."""
        out: dict[str, Any] = {
            "config": self.config.to_dict(),
            "layers": self.layers,
            "trials_requested": self.trials_requested,
            "diverged": self.diverged,
            "diverged_at": list(self.diverged_at) if self.diverged_at else None,
            "divergence_reason": self.divergence_reason,
            "version": _core.__version__,
            "drift": self.drift,
        }
        for k in METRICS:
            out[k] = getattr(self, k).tolist()
        if self.faults:
            out["faults"] = {k: v.tolist() for k, v in self.faults.items()}
        return out

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes `path` (JSON: metrics, configuration, seeds) and, with traces, `path`.npz
        beside it. Both writes are atomic (temporary file, then rename)."""
        path = Path(path)
        _atomic_write(path, json.dumps(self.summary(), indent=1).encode())
        if self.traces is not None:
            tmp = path.with_name(path.name + ".npz.tmp")
            with open(tmp, "wb") as fh:
                np.savez_compressed(fh, **self.traces)
            os.replace(tmp, path.with_name(path.name + ".npz"))

    @classmethod
    def from_summary(cls, data: dict[str, Any],
                     traces: dict[str, np.ndarray] | None = None) -> Result:
        """The inverse of `summary` (traces are kept separately)."""
        try:
            cfg = ExperimentConfig.from_dict(data["config"])
            arrays = {k: np.asarray(data[k], dtype=float) for k in METRICS}
            at = data.get("diverged_at")
            return cls(config=cfg, diverged=bool(data["diverged"]),
                       diverged_at=(float(at[0]), int(at[1])) if at else None,
                       divergence_reason=data.get("divergence_reason", ""), traces=traces,
                       trials_requested=int(data.get("trials_requested", 0)),
                       layers=int(data.get("layers", 0)),
                       faults={k: np.asarray(v, dtype=np.int64)
                               for k, v in data.get("faults", {}).items()}, **arrays)
        except (KeyError, TypeError) as e:
            raise ValueError(f"not a neuroadaptive result: missing or bad field {e}") from None

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Result:
        """Reads what `save` wrote (traces too when the .npz exists)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not a neuroadaptive result file ({e})") from None
        npz = path.with_name(path.name + ".npz")
        return cls.from_summary(data, dict(np.load(npz)) if npz.exists() else None)


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def drift_summary(rms_deg: Sequence[float] | np.ndarray,
                  max_weight: Sequence[float] | np.ndarray) -> dict[str, float | int | None]:
    """What a learning curve kept: `best_rms_deg` and its 1-based `best_trial`;
    `final_rms_deg`, the mean of the last 10 trials (fewer if the run is shorter);
    `final_over_best`; `trend`, the mean RMS of the last tenth of the trials over that of the
    middle tenth (> 1: rising over the second half); `weight_growth`, max |w| at the last
    trial over max |w| at the middle trial (the growth over the last half of the run).
    None where a run is too short (fewer than 10 trials for the trend) or empty."""
    r = np.asarray(rms_deg, dtype=float).ravel()
    w = np.asarray(max_weight, dtype=float).ravel()
    out: dict[str, float | int | None] = dict.fromkeys(
        ("best_rms_deg", "best_trial", "final_rms_deg", "final_over_best", "trend",
         "weight_growth"))
    if not r.size:
        return out
    n = r.size
    best = float(np.min(r))
    final = float(np.mean(r[-min(10, n):]))
    out.update(best_rms_deg=best, best_trial=int(np.argmin(r)) + 1, final_rms_deg=final,
               final_over_best=final / best if best > 0 else None)
    if n >= 10:
        tenth = n // 10
        mid = float(np.mean(r[n // 2 - tenth // 2: n // 2 - tenth // 2 + tenth]))
        out["trend"] = float(np.mean(r[-tenth:])) / mid if mid > 0 else None
    if w.size == n and n >= 2 and w[n // 2 - 1] > 0:
        out["weight_growth"] = float(w[-1] / w[n // 2 - 1])
    return out


#: trials_to_converge: relative band around the final RMS, and how many trials it must hold.
DEFAULT_TOLERANCE = 0.05
DEFAULT_WINDOW = 10


def trials_to_converge(rms: Sequence[float] | np.ndarray, tol: float = DEFAULT_TOLERANCE, *,
                       window: int = DEFAULT_WINDOW, atol: float = 0.0,
                       diverged: bool = False) -> int | None:
    """Trials to converge: the 1-based number n of the first trial from which the RMS stays in
    the band |rms_k - rms_final| <= max(tol * rms_final, atol) through the last trial.

    A run counts as converged only when it sat in that band for at least `window` trials at the
    end (n <= N - window + 1, N trials); otherwise (still settling, too short), when it
    `diverged`, or when any RMS is non-finite, the answer is None. Looking back from the end
    makes a learning curve that passes through the band early and leaves it again (drift,
    bursting) count from its last entry, not its first.
    """
    if not (math.isfinite(tol) and tol >= 0 and math.isfinite(atol) and atol >= 0):
        raise ValueError(f"trials_to_converge: tol and atol must be finite and >= 0, "
                         f"got {tol!r}, {atol!r}")
    if not isinstance(window, int) or window < 1:
        raise ValueError(f"trials_to_converge: window must be an int >= 1, got {window!r}")
    r = np.asarray(rms, dtype=float).ravel()
    if diverged or r.size < window or not np.all(np.isfinite(r)):
        return None
    band = max(tol * abs(r[-1]), atol)
    outside = np.flatnonzero(np.abs(r - r[-1]) > band)
    n = int(outside[-1]) + 2 if outside.size else 1
    return n if r.size - n + 1 >= window else None


def run(cfg: ExperimentConfig, trials: int = 150, *, progress: bool = False,
        traces: bool | Sequence[int] = False, trace_every: int = 20,
        checkpoint: str | os.PathLike[str] | None = None,
        checkpoint_every: int = 10) -> Result:
    """Runs `trials` back-to-back trials of `cfg` in the Rust core.

    `traces=True` keeps every trial's decimated signals (one row every `trace_every` fast
    steps); a sequence of trial indices keeps only those. A divergence ends the run early
    and is reported in the result, never raised.

    `checkpoint=PATH` saves the whole run (plant, controller, network, learner, metrics so
    far, configuration) to PATH every `checkpoint_every` trials and at the end, atomically,
    and resumes from PATH when it exists: a run killed at any moment ends with a result
    identical to an uninterrupted one. A checkpoint of another configuration, or a damaged
    one, is a ValueError that says which; it is never partly restored. Traces are not kept
    across a checkpoint (`traces` with `checkpoint` is a ValueError).
    """
    if not isinstance(cfg, ExperimentConfig):
        raise TypeError(f"cfg: must be an ExperimentConfig (neuroadaptive.paper.experiment(n) "
                        f"or ExperimentConfig(...)), got {type(cfg).__name__}")
    if not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials: must be an int >= 1, got {trials!r}")
    if not isinstance(trace_every, int) or trace_every < 1:
        raise ValueError(f"trace_every: must be an int >= 1, got {trace_every!r}")
    ckpt = _Checkpoint(cfg, trials, checkpoint, checkpoint_every, traces)
    core = ckpt.core_config()
    sim = _core.Simulation(cfg.build_arm(), core)
    keep = (set(range(trials)) if traces is True else set(traces) if traces else set())
    rows: list[dict[str, Any]] = ckpt.resume(sim)
    kept: dict[str, list[np.ndarray]] = {}
    bar = Progress(trials, cfg.name or "run", progress, unit="trial")
    bar.set(len(rows))
    for k in range(len(rows), trials):
        out = sim.run_trial(trace_every if k in keep else 0)
        if out is None:
            break
        metrics, trace = out
        if trace is not None and trace["t"].size:
            trace["trial"] = np.full(trace["t"].shape, k)
            for name, arr in trace.items():
                kept.setdefault(name, []).append(arr)
        if metrics is None:  # diverged during this trial; its trace is kept up to there
            break
        rows.append(metrics)
        ckpt.after_trial(sim, rows)
        bar.advance(rms=math.degrees(metrics["rms"]))
    ckpt.finish(sim, rows)
    bar.close()
    div = sim.diverged()
    col = {name: np.array([r[key] for r in rows], dtype=float) for name, key in (
        ("rms_deg", "rms"), ("max_error_deg", "max_error"), ("max_weight", "max_weight"),
        ("saturation", "saturation"), ("clamps", "clamps"), ("collisions", "collisions"))}
    for name in ("rms_deg", "max_error_deg"):
        col[name] = np.degrees(col[name])
    rms_joint = np.degrees(np.array([r["rms_joint"] for r in rows], dtype=float).reshape(-1, 2))
    return Result(
        config=cfg, rms_joint_deg=rms_joint, diverged=div is not None,
        diverged_at=(div[0], div[1]) if div else None, divergence_reason=div[2] if div else "",
        traces={k: np.concatenate(v) for k, v in kept.items()} if kept else None,
        trials_requested=trials, layers=core["layers"], faults=_fault_arrays(rows), **col,
    )


def _fault_arrays(rows: Sequence[dict[str, Any]]) -> dict[str, np.ndarray]:
    """Per-trial fault counters (`FAULT_COUNTERS`) of the metric rows."""
    return {name: np.array([{**r["faults"], **r["injected"]}[name] for r in rows],
                           dtype=np.int64) for name in FAULT_COUNTERS}


#: The `meta` format of a run checkpoint.
_CHECKPOINT_FORMAT = "neuroadaptive.run/1"


class _Checkpoint:
    """`run`'s checkpoint: the core's `Simulation.save` with the configuration and the
    per-trial metrics so far as JSON in its `meta` section (one atomic, checksummed file)."""

    def __init__(self, cfg: ExperimentConfig, trials: int,
                 path: str | os.PathLike[str] | None, every: int,
                 traces: bool | Sequence[int]) -> None:
        self.cfg, self.trials = cfg, trials
        self.path = Path(path) if path is not None else None
        self.every = every
        self.meta: dict[str, Any] | None = None
        if self.path is None:
            return
        if not isinstance(every, int) or isinstance(every, bool) or every < 1:
            raise ValueError(f"checkpoint_every: must be an int >= 1, got {every!r}")
        if traces:
            raise ValueError("traces: not kept across a checkpoint; run without checkpoint= "
                             "to keep traces")
        if self.path.exists():
            self.meta = self._read_meta()

    def _read_meta(self) -> dict[str, Any]:
        assert self.path is not None
        raw = _core.checkpoint_meta(self.path)  # checks the whole file first
        try:
            meta = json.loads(raw)
            ok = meta.get("format") == _CHECKPOINT_FORMAT
        except (ValueError, AttributeError):
            ok = False
        if not ok:
            raise ValueError(f"checkpoint {self.path}: not a checkpoint of neuroadaptive.run")
        saved = {k: v for k, v in meta["config"].items() if k not in ("name", "notes")}
        mine = {k: v for k, v in self.cfg.to_dict().items() if k not in ("name", "notes")}
        if saved != mine:
            diff = sorted(k for k in set(saved) | set(mine) if saved.get(k) != mine.get(k))
            shown = ", ".join(f"{k}={saved.get(k)!r} (this run: {mine.get(k)!r})" for k in diff)
            raise ValueError(f"checkpoint {self.path}: wrong configuration: made for another "
                             f"configuration ({shown})")
        if len(meta["rows"]) > self.trials:
            raise ValueError(f"checkpoint {self.path}: holds {len(meta['rows'])} trials, more "
                             f"than trials={self.trials}")
        return dict(meta)

    def core_config(self) -> dict[str, Any]:
        """The core configuration; a resumed `layers="fit"` run keeps the checkpoint's size."""
        if self.meta is not None and self.cfg.layers == "fit":
            core = self.cfg.replace(layers=int(self.meta["layers"])).core_config()
            core["memory"] = int(self.meta["memory"])
            return core
        self.core = self.cfg.core_config()
        return self.core

    def resume(self, sim: _core.Simulation) -> list[dict[str, Any]]:
        """The metrics so far, after restoring `sim` (nothing without a checkpoint)."""
        if self.meta is None:
            return []
        assert self.path is not None
        sim.load(self.path)
        self.core = {"layers": self.meta["layers"], "memory": self.meta["memory"]}
        return list(self.meta["rows"])

    def save(self, sim: _core.Simulation, rows: list[dict[str, Any]]) -> None:
        if self.path is None:
            return
        meta = {"format": _CHECKPOINT_FORMAT, "config": self.cfg.to_dict(), "rows": rows,
                "layers": self.core["layers"], "memory": self.core["memory"]}
        sim.save(self.path, json.dumps(meta).encode())

    def after_trial(self, sim: _core.Simulation, rows: list[dict[str, Any]]) -> None:
        if self.path is not None and len(rows) % self.every == 0 and len(rows) < self.trials:
            self.save(sim, rows)

    def finish(self, sim: _core.Simulation, rows: list[dict[str, Any]]) -> None:
        self.save(sim, rows)


def run_many(cfgs: Sequence[ExperimentConfig], trials: int = 150, *, threads: int | None = None,
             progress: bool = False, traces: bool | Sequence[int] = False,
             trace_every: int = 20, executor: Executor | None = None) -> list[Result]:
    """Runs independent experiments in parallel threads (the core releases the GIL), in order.
    The results are bit-identical to running each alone. `executor`: a thread pool to share
    (e.g. one for every section of a report, so that no core idles between sections); by
    default a pool of `threads` threads for this call."""
    cfgs = list(cfgs)
    for i, c in enumerate(cfgs):
        if not isinstance(c, ExperimentConfig):
            raise TypeError(f"cfgs[{i}]: must be an ExperimentConfig, got {type(c).__name__}")
    threads = threads or os.cpu_count() or 1
    with contextlib.nullcontext(executor) if executor is not None else ThreadPoolExecutor(
            max_workers=max(1, min(threads, len(cfgs) or 1))) as pool:
        futures = [pool.submit(run, c, trials, progress=False, traces=traces,
                               trace_every=trace_every) for c in cfgs]
        return _collect(futures, trials, progress)


def _collect(futures: Sequence[Future[Result]], trials: int, progress: bool) -> list[Result]:
    """The results of runs of `trials` trials submitted to an executor, in order, with
    `run_many`'s progress bar; the first run that raised raises."""
    with Progress(len(futures), f"{len(futures)} runs x {trials} trials", progress,
                  unit="run") as bar:
        for fut in as_completed(futures):
            res = fut.result() if fut.exception() is None else None
            bar.advance(rms=res.final_rms_deg if res is not None else None)
    return [f.result() for f in futures]
