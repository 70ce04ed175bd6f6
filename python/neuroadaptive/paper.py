"""The paper's experiments as `ExperimentConfig` presets, and its published numbers.

`experiment(n)` is Table 5's row n with the constants of section 4.4 exactly as the paper
states them; `baseline(name)` is one of Fig. 3's linear controllers; `variant(cfg, name)` is
one of the named variants (`VARIANTS`: `as_stated`, `learning`, `robust`). The tables
themselves live in `neuroadaptive._tables` (re-exported here).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from neuroadaptive._tables import (
    CONTROLLER,
    FIG3,
    PLATFORM,
    TABLE1,
    TABLE2,
    TABLE3,
    TABLE4,
    TABLE5,
)
from neuroadaptive.experiment import (
    ARMS,
    CALIBRATED_PLANT,
    DEFAULT_PLANT,
    IDENTIFIED_PLANT,
    ROBUST_PARAMETERS,
    ExperimentConfig,
)

__all__ = ["CONTROLLER", "FIG3", "PLATFORM", "TABLE1", "TABLE2", "TABLE3", "TABLE4", "TABLE5",
           "BASELINES", "CALIBRATED_PLANT", "CALIBRATION_NOTE", "DEFAULT_PLANT_NAME",
           "INTEGRATED_RULE", "PLANTS", "ROBUST", "ROBUST_KEYWORDS", "weight_bound",
           "VARIANTS", "Change", "baseline", "experiment", "learning_changes",
           "robust_changes", "variant", "variant_changes"]

#: The named plants: name -> every field of `neuroadaptive.experiment.PLANT_FIELDS` (what the
#: paper does not give of the robot and its drive). "identified" is the twin, identified
#: against every measurement of the robot without the network (the default;
#: docs/paper.md#d20-the-identification); "calibrated" the first calibration, one friction
#: value for both rotors fitted to Fig. 3 alone
#: (docs/paper.md#d5-rotor-friction-and-the-calibration).
PLANTS: Mapping[str, Mapping[str, Any]] = MappingProxyType({"identified": IDENTIFIED_PLANT,
                                                           "calibrated": CALIBRATED_PLANT})

#: The name of the plant `ExperimentConfig`'s defaults describe.
DEFAULT_PLANT_NAME = next(n for n, p in PLANTS.items() if p == DEFAULT_PLANT)


def _plant(plant: str | None) -> dict[str, Any]:
    """The fields of the named plant `plant` (None: the default plant)."""
    if plant is None:
        return {}
    if plant not in PLANTS:
        raise ValueError(f"plant: must be one of {', '.join(map(repr, PLANTS))}, got {plant!r}")
    return dict(PLANTS[plant])
CALIBRATION_NOTE = (
    "The paper gives no rotor friction and no payload inertia; `neuroadaptive.calibration` "
    "identifies them from the paper's own measurements of the real robot. Payload inertia: "
    "solved from section 4.1's 2.0 Hz second locked-rotor frequency with the payload (a point "
    "mass gives 3.03 Hz); it then predicts 0.489 Hz for the first (paper 0.5). Rotor friction "
    "b phi' + F_c tanh(phi'/0.05), one value for both rotors: a 6x6 grid and Nelder-Mead on "
    "the squared log-ratios of Fig. 3's two RMS values (backstepping 5.0 deg, tuned PID "
    "8.2 deg, each over three trials), subject to the pretuned PID diverging (Fig. 3). The "
    "fit leaves large residuals: 1.47 deg against 5.0 and 4.77 against 8.2. Without the "
    "divergence constraint b = 0.46, F_c = 0.20 gives 4.05 and 9.59 deg, but then the "
    "pretuned PID is stable: no friction matches all three observations. Table 2's "
    "Ziegler-Nichols experiment on the model gives Ku = K = 4 N m/rad for both joints "
    "(paper 0.875 and 3) with Pu within 10 % of the paper's; neither a transport delay nor "
    "an actuator lag explains the paper's Ku, so none is added."
)


#: Fig. 3's linear baselines.
BASELINES = ("backstepping", "pid_tuned", "pid_pretuned")

#: The rule standing for the paper's "numerical integration ... based on the 5th-order
#: Simpson's rule" (section 4.4): the causal Simpson-type rule over the latest samples.
INTEGRATED_RULE = "simpson"


def experiment(n: int, plant: str | None = None, **changes: object) -> ExperimentConfig:
    """Table 5's experiment `n` (1-4): network rate, update method and layers as printed,
    gamma = 0.2, nu = 2, Lambda = G_i = 1, ||phi|| <= 0.1, 40,000 cells, q = 10, 0.54 kg
    payload, on the named plant `plant` (`PLANTS`; None: the default plant). `changes` are
    applied on top (validated). For compatibility `plant` also takes an arm, "flexible" or
    "rigid" (`ExperimentConfig.plant`)."""
    rows = {row["id"]: row for row in TABLE5}
    if n not in rows:
        raise ValueError(f"experiment: must be one of {sorted(rows)}, got {n!r}")
    row = rows[n]
    update = "delta" if row["update"] == "delta" else INTEGRATED_RULE
    if plant in ARMS:
        changes = {"plant": plant, **changes}
        plant = None
    cfg = ExperimentConfig(
        frequency_hz=float(row["frequency_hz"]), layers=int(row["layers"]), update=update,
        gamma=CONTROLLER["gamma"], nu=CONTROLLER["nu"], norm=CONTROLLER["phi_norm_max"],
        payload=PLATFORM["payload_kg"], name=f"experiment {n}", **_plant(plant),
    )
    return cfg.replace(**changes) if changes else cfg


def baseline(name: str, plant: str | None = None, **changes: object) -> ExperimentConfig:
    """Fig. 3's linear baselines with the 0.54 kg payload: "backstepping" (eqs. 56-58 with
    mu_k = 0), "pid_tuned" (Table 2, tuned with the payload), "pid_pretuned" (Table 2, tuned
    without it), on the named plant `plant` (`PLANTS`; None: the default plant; an arm,
    "flexible" or "rigid", as in `experiment`)."""
    if name not in BASELINES:
        raise ValueError(f"baseline: must be one of {', '.join(map(repr, BASELINES))}, "
                         f"got {name!r}")
    if plant in ARMS:
        changes = {"plant": plant, **changes}
        plant = None
    fields = _plant(plant)
    if name == "backstepping":
        cfg = ExperimentConfig(network=False, payload=PLATFORM["payload_kg"], name=name,
                               **fields)
    else:
        cfg = ExperimentConfig(controller="pid", pid=name.removeprefix("pid_"), network=False,
                               payload=PLATFORM["payload_kg"], name=name, **fields)
    return cfg.replace(**changes) if changes else cfg


#: The named variants of a network experiment: `as_stated` (section 4.4's constants exactly),
#: `learning` (the smallest changes that let the network learn) and `robust` (the
#: configuration the project recommends: it learns and its learning lasts).
VARIANTS = ("as_stated", "learning", "robust")

#: The `robust` variant's parameters. Output smoothing with the gain `smoothing = kappa / h^2`
#: (h the network period: the penalty is on the output's rate of change, (y_k - y_(k-1)) / h)
#: and leakage `nu`, both from `neuroadaptive.longrun.tune()` (a sweep on the calibrated plant,
#: experiments 2 and 4, 1000 trials; rerun with `neuroadaptive longrun --tune --out DIR`);
#: the projection of every weight onto |w| <= w_max with `w_max = bound_factor u_max / (m c)`
#: (m layers of basis value c: the network's output can never exceed bound_factor times the
#: torque limit; docs/paper.md#r5-what-is-known-about-boundedness); and the learning rate of
#: `neuroadaptive.longrun.tune_preset()` (candidates side by side on plants drawn from
#: `sweep.UNCERTAIN` with its own seed; rerun with `neuroadaptive longrun --tune-preset --out
#: DIR`): `modifications` added to the two, with the rate `gamma_per_s` (a step per second:
#: the delta rule's gamma is gamma_per_s h, an integrated rule's gamma_per_s) and `epsilon`;
#: the velocity filter's cutoff `filter_hz` (section 4.1's text, not its formula:
#: docs/paper.md#d7-the-velocity-filter), kappa at that cutoff and the step, from
#: `tune_preset`'s strict test on drawn plants (`--candidates filters`, `kappa`, `preset-step`).
#: `network_filter_hz` (the network's own velocity filter) is off: the strict test chose 18.75
#: Hz (`--candidates network-filters`) and the Monte Carlo did not confirm it
#: (docs/paper.md#r3-the-recommended-configuration-and-how-it-was-chosen). `link_error` (u_k
#: learning from z_3 + c z_1) is off: the strict test kept z_3 alone (`--candidates
#: link-error`). `mean_error` (the update learning from the period's mean of zeta) is off: the
#: strict test chose it with `network_filter_hz=18.75` (`--candidates mean-error`) and the
#: Monte Carlo passed 18 of 20 with it. `rms_norm` (the error-normalised rate's norm from the
#: period's RMS error) is off: with the mean it ties the preset (`--candidates mean-rms`),
#: and its Monte Carlo passed 18 of 20.
ROBUST: dict[str, Any] = {"kappa": 1e-2, "nu": 0.0, "bound_factor": 2.0,
                          "modifications": ("error_normalized",), "gamma_per_s": 20.0,
                          "epsilon": 0.1, "filter_hz": 25.0, "network_filter_hz": None,
                          "link_error": None, "mean_error": False,
                          "rms_norm": False}


def weight_bound(cfg: ExperimentConfig, bound_factor: float = ROBUST["bound_factor"]) -> float:
    """The projection bound w_max of `cfg`'s network for which its output, at most m c w_max
    (m layers of basis value c), is `bound_factor` x the torque limit u_max."""
    m = cfg.resolved_layers()
    c = cfg.norm / math.sqrt(m) if cfg.norm_reading == "euclidean" else cfg.norm
    return bound_factor * cfg.u_max / (m * c)


@dataclass(frozen=True)
class Change:
    """One named departure from the paper's stated constants."""

    field: str
    value: Any
    reason: str


def learning_changes(cfg: ExperimentConfig) -> tuple[Change, ...]:
    """The `learning` variant's changes for `cfg`, each justified in one sentence."""
    nu = 0.1 * cfg.norm**2
    changes = [
        Change("nu", nu, f"nu = 2 makes a settled weight w* = c zeta / nu, so the network adds "
               f"only ||phi||^2 / nu = {cfg.norm**2 / 2.0:g} times zeta "
               f"(docs/paper.md#d3-weight-update-scaling); nu = ||phi||^2 / 10 = {nu:g} lets "
               f"it learn a feedforward term while still leaking."),
    ]
    if cfg.plant == "flexible":
        changes.append(Change(
            "learn", (False, False, False, False, True, True),
            "only the torque output u_k learns: mu_1k and mu_2k jump at every network "
            "sample, so z2 and z3 jump with them and the terms to learn contain their "
            "derivatives, which drives drift and bursting "
            "(docs/paper.md#d4-bursting-and-which-outputs-learn)."))
    if cfg.update != "delta":
        h = 1.0 / cfg.frequency_hz
        changes.append(Change(
            "gamma", cfg.gamma / h,
            f"eq. (12) integrated over h = {h:g} s moves a weight by h gamma (...) per update "
            f"while eq. (36) moves it by gamma (...); gamma / h gives both rules the same step "
            f"per update, so the comparison isolates the quadrature "
            f"(docs/paper.md#d14-the-integrated-update-and-the-same-gamma)."))
    return tuple(changes)


def robust_changes(cfg: ExperimentConfig, *, kappa: float = ROBUST["kappa"],
                   nu: float = ROBUST["nu"], bound_factor: float = ROBUST["bound_factor"],
                   modifications: tuple[str, ...] = ROBUST["modifications"],
                   gamma_per_s: float = ROBUST["gamma_per_s"],
                   gamma: float | None = None,
                   epsilon: float = ROBUST["epsilon"],
                   filter_hz: float | None = ROBUST["filter_hz"],
                   network_filter_hz: float | None = ROBUST["network_filter_hz"],
                   link_error: float | None = ROBUST["link_error"],
                   mean_error: bool = ROBUST["mean_error"],
                   rms_norm: bool = ROBUST["rms_norm"],
                   ) -> tuple[Change, ...]:
    """The `robust` variant's changes for `cfg`: the `learning` changes (its leakage replaced
    by `nu`, its rate by `gamma_per_s`), then output smoothing with gain `kappa / h^2`, the
    projection onto |w| <= `weight_bound(cfg, bound_factor)` and `modifications` with
    `epsilon`.

    The rate is a step per second, `gamma_per_s`: the delta rule's gamma is `gamma_per_s h`
    (0.2 at 100 Hz, 0.4 at 50 Hz) and an integrated rule's is `gamma_per_s` (eq. 12 integrates
    it over h), so the network corrects as much per second at every update rate; `gamma` (a
    delta-rule step per update, gamma / h for an integrated rule) overrides it.

    `filter_hz` (None: `cfg`'s own filter, unchanged) sets the cutoff of section 4.1's velocity
    filter, `filter_omega_f = 2 pi filter_hz`, for the fast loop (and for the network, without
    `network_filter_hz`). The
    filter's lag at the flexible arm's 2.6 Hz mode is what makes the backstepping loop of
    eqs. (56)-(58) unstable on plants with heavy rotor friction, and an unstable fast loop is
    what the network cannot learn against (docs/paper.md#r4-the-long-run); the paper's text
    gives 25 Hz, its formula 12.5 Hz (docs/paper.md#d7-the-velocity-filter).
    `network_filter_hz` (None: the network reads the fast loop's filter) gives the network a
    velocity filter of its own with that cutoff (`network_filter_omega_f`): its inputs and its
    error are sampled at 50-100 Hz, and the loop's 25 Hz filter passes them the encoders'
    quantisation noise, which the network learns (docs/paper.md#r4-the-long-run).
    `link_error` (None: eq. 36's z_3 alone) makes the torque outputs u_k learn from z_3 + c z_1,
    c = `link_error` (`ExperimentConfig.link_error`, flexible arm): mu_1k, which would take the
    link-side terms that enter through z_1, does not learn here, and with z_3 alone the
    network settles where phi_k z_3 averages to zero, which need not be the smallest link
    error (docs/paper.md#r4-the-long-run). `mean_error` (False: eq. 36's zeta_k at the
    sample) makes the update learn from the mean of the fast loop's zeta over the period
    that ends at the sample (`ExperimentConfig.mean_error`): an integrate-and-dump filter in
    front of the network's sampler, which keeps the encoders' noise above its Nyquist
    frequency out of what it learns. `rms_norm` (False: the size of the error it learns from)
    normalises the error-normalised rate by the RMS of the fast loop's errors over the period
    (`ExperimentConfig.rms_norm`): with the mean alone, the normalisation loses the noise
    power that ||zeta_k|| carries, and gamma / (epsilon + ||zeta||) grows toward
    gamma / epsilon as the network converges."""
    omega_f = _filter_omega(cfg, filter_hz)
    network_omega_f = _filter_omega(cfg, network_filter_hz, "network_filter_hz")
    h = 1.0 / cfg.frequency_hz
    learning = [c for c in learning_changes(cfg) if c.field not in ("nu", "gamma")]
    w_max = weight_bound(cfg, bound_factor)
    if gamma is None:
        rate = gamma_per_s * h if cfg.update == "delta" else gamma_per_s
        step = (f"gamma = {gamma_per_s:g} /s" + (f" x h = {rate:g}" if cfg.update == "delta"
                                                 else "") + " (a step per second)")
    else:
        rate = gamma if cfg.update == "delta" else gamma / h
        step = f"gamma = {gamma:g}" + (f" / h = {rate:g}" if cfg.update != "delta" else "")
    normalised = any(m in ROBUST_PARAMETERS["epsilon"] for m in modifications)
    return (
        *learning,
        Change("nu", nu, (f"leakage nu = {nu:g} on the active cells (sigma-modification, "
                          f"eq. 36) on top of the smoothing." if nu > 0 else
                          "no leakage: output smoothing alone keeps the weights bounded in "
                          "the tuning sweep, and leakage biases the learned term toward zero "
                          "(each weight settles at phi zeta / nu), which costs accuracy.")),
        Change("robust", ("output_smoothing", "projection", *modifications),
               "with encoder quantisation and filtered velocities the network learns noise "
               "finer than the distance its inputs travel in one period, and the learning "
               "drifts back toward the baseline (docs/paper.md#robust-weight-updates); "
               "penalising the output's change between consecutive samples removes that "
               "roughness, along every input, and keeps what was learned; the projection "
               "bounds every weight by construction"
               + ("; the rate is normalised so that it is set by the network, not by the "
                  "plant's error scale (neuroadaptive.longrun.tune_preset)." if normalised
                  else ".")),
        Change("smoothing", kappa / h**2,
               f"kappa / h^2 with kappa = {kappa:g} and h = {h:g} s: the penalty is on the "
               f"output's rate of change (y_k - y_(k-1)) / h, so one kappa serves every rate; "
               f"kappa from neuroadaptive.longrun.tune_preset at the preset's filter cutoff "
               f"(plants drawn with their own seed, the strict test)."),
        Change("w_max", w_max,
               f"|w| <= {w_max:.4g}: the network's output is at most m c w_max = "
               f"{bound_factor:g} x the torque limit u_max = {cfg.u_max:g} N m, a bound the "
               f"learning does not reach on the calibrated plant "
               f"(docs/paper.md#r5-what-is-known-about-boundedness)."),
        Change("gamma", rate,
               step + " from neuroadaptive.longrun.tune_preset (plants drawn from "
               "sweep.UNCERTAIN with its own seed, the strict test)."),
        Change("epsilon", epsilon if normalised else 0.0,
               f"the normalisation's floor epsilon = {epsilon:g} (tune_preset)." if normalised
               else "no normalised rate."),
        *(() if omega_f is None else (Change(
            "filter_omega_f", omega_f,
            f"velocity filter cutoff {filter_hz:g} Hz (omega_f = {omega_f:.6g} rad/s): the "
            f"lag of a lower cutoff at the arm's 2.6 Hz mode can make the backstepping loop "
            f"unstable on plants with heavy rotor friction, a growing oscillation that the "
            f"network cannot learn against (docs/paper.md#r4-the-long-run)."),)),
        *(() if network_omega_f is None else (Change(
            "network_filter_omega_f", network_omega_f,
            f"the network's own velocity filter at {network_filter_hz:g} Hz (omega_f = "
            f"{network_omega_f:.6g} rad/s), the fast loop keeping its own: the network samples "
            f"its inputs and its error at {cfg.frequency_hz:g} Hz, and the encoders' "
            f"quantisation noise that the loop's filter passes is what it learns as it "
            f"settles (docs/paper.md#r4-the-long-run)."),)),
        *(() if link_error is None else (Change(
            "link_error", link_error,
            f"u_k learns from z_3 + {link_error:g} z_1 in place of eq. (36)'s z_3: the "
            f"link-side terms enter through z_1 and mu_1k, which would take them, does not "
            f"learn, so with z_3 alone the network settles where phi_k z_3 averages to zero, "
            f"not where the link error is smallest (docs/paper.md#r4-the-long-run)."),)),
        *(() if not mean_error else (Change(
            "mean_error", True,
            f"the update learns from the mean of the fast loop's zeta over each "
            f"{1000 * h:g} ms period in place of zeta_k at the sample (eq. 36): the mean is "
            f"an anti-aliasing filter in front of the {cfg.frequency_hz:g} Hz sampler (zero "
            f"at every multiple of {cfg.frequency_hz:g} Hz, {500 * h:g} ms of delay), and "
            f"the encoders' noise aliased into zeta_k is what the network learns as it "
            f"settles (docs/paper.md#r4-the-long-run)."),)),
        *(() if not rms_norm else (Change(
            "rms_norm", True,
            f"the error-normalised rate's norm is the RMS of the fast loop's errors over each "
            f"{1000 * h:g} ms period, while the update learns along its error: the RMS keeps "
            f"the noise power that ||zeta_k|| carries, which the period's mean removes, so "
            f"the step does not grow toward gamma / epsilon as the network converges "
            f"(docs/paper.md#r3-the-recommended-configuration-and-how-it-was-chosen)."),)),
    )


def _filter_omega(cfg: ExperimentConfig, filter_hz: float | None,
                  name: str = "filter_hz") -> float | None:
    """`2 pi filter_hz` (rad/s), validated: a finite number of Hz, > 0 and below the fast
    rate's Nyquist frequency; None stays None."""
    if filter_hz is None:
        return None
    if (isinstance(filter_hz, bool) or not isinstance(filter_hz, int | float)
            or not math.isfinite(filter_hz) or not 0.0 < filter_hz < 0.5 * cfg.fast_hz):
        raise ValueError(f"{name}: must be a number of Hz > 0 and below half the fast rate "
                         f"({0.5 * cfg.fast_hz:g} Hz), or None, got {filter_hz!r}")
    return 2.0 * math.pi * float(filter_hz)


#: The keywords `variant(cfg, "robust", ...)` passes on to `robust_changes`.
ROBUST_KEYWORDS = tuple(p for p in inspect.signature(robust_changes).parameters if p != "cfg")


def variant_changes(cfg: ExperimentConfig, name: str,
                    **params: Any) -> tuple[Change, ...]:
    """The changes that variant `name` (`VARIANTS`) applies to `cfg`, each with its reason.
    `params` go to `robust_changes` (`ROBUST_KEYWORDS`; the other variants take none)."""
    if name not in VARIANTS:
        raise ValueError(f"variant: must be one of {', '.join(map(repr, VARIANTS))}, "
                         f"got {name!r}")
    unknown = sorted(set(params) - set(ROBUST_KEYWORDS if name == "robust" else ()))
    if unknown:
        takes = (f"takes {', '.join(ROBUST_KEYWORDS)}" if name == "robust"
                 else "takes no parameters")
        raise ValueError(f"{unknown[0]}: not a parameter of variant {name!r} ({name!r} {takes})")
    if name == "as_stated":
        return ()
    if name == "learning":
        return learning_changes(cfg)
    return robust_changes(cfg, **params)


def variant(cfg: ExperimentConfig, name: str, **params: Any) -> ExperimentConfig:
    """`cfg` in variant `name` (`VARIANTS`), renamed "<name> (<variant>)"; `params` go to
    `robust_changes` (`paper.variant(cfg, "robust", filter_hz=None)` keeps `cfg`'s filter)."""
    changes = variant_changes(cfg, name, **params)
    label = name.replace("_", " ")
    return cfg.replace(name=f"{cfg.name} ({label})" if cfg.name else label,
                       **{c.field: c.value for c in changes})
