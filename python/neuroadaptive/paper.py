"""The paper's experiments as `ExperimentConfig` presets, and its published numbers.

`experiment(n)` is Table 5's row n with the constants of section 4.4 exactly as the paper
states them; `baseline(name)` is one of Fig. 3's linear controllers. The tables themselves
live in `neuroadaptive._tables` (re-exported here).
"""

from __future__ import annotations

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
from neuroadaptive.experiment import CALIBRATED_PLANT as _CALIBRATED
from neuroadaptive.experiment import ExperimentConfig

__all__ = ["CONTROLLER", "FIG3", "PLATFORM", "TABLE1", "TABLE2", "TABLE3", "TABLE4", "TABLE5",
           "BASELINES", "CALIBRATED_PLANT", "CALIBRATION_NOTE", "INTEGRATED_RULE", "baseline",
           "experiment"]

#: The plant parameters the paper does not give, as calibrated (`neuroadaptive.calibration`);
#: they are `ExperimentConfig`'s defaults, so every preset runs on the calibrated plant.
CALIBRATED_PLANT = {k: (v, v) if k.startswith("rotor_") else v
                    for k, v in _CALIBRATED.items()}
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


def experiment(n: int, **changes: object) -> ExperimentConfig:
    """Table 5's experiment `n` (1-4): network rate, update method and layers as printed,
    gamma = 0.2, nu = 2, Lambda = G_i = 1, ||phi|| <= 0.1, 40,000 cells, q = 10, 0.54 kg
    payload. `changes` are applied on top (validated)."""
    rows = {row["id"]: row for row in TABLE5}
    if n not in rows:
        raise ValueError(f"experiment: must be one of {sorted(rows)}, got {n!r}")
    row = rows[n]
    update = "delta" if row["update"] == "delta" else INTEGRATED_RULE
    cfg = ExperimentConfig(
        frequency_hz=float(row["frequency_hz"]), layers=int(row["layers"]), update=update,
        gamma=CONTROLLER["gamma"], nu=CONTROLLER["nu"], norm=CONTROLLER["phi_norm_max"],
        payload=PLATFORM["payload_kg"], name=f"experiment {n}",
    )
    return cfg.replace(**changes) if changes else cfg


def baseline(name: str, **changes: object) -> ExperimentConfig:
    """Fig. 3's linear baselines with the 0.54 kg payload: "backstepping" (eqs. 56-58 with
    mu_k = 0), "pid_tuned" (Table 2, tuned with the payload), "pid_pretuned" (Table 2, tuned
    without it)."""
    if name not in BASELINES:
        raise ValueError(f"baseline: must be one of {', '.join(map(repr, BASELINES))}, "
                         f"got {name!r}")
    if name == "backstepping":
        cfg = ExperimentConfig(network=False, payload=PLATFORM["payload_kg"], name=name)
    else:
        cfg = ExperimentConfig(controller="pid", pid=name.removeprefix("pid_"), network=False,
                               payload=PLATFORM["payload_kg"], name=name)
    return cfg.replace(**changes) if changes else cfg
