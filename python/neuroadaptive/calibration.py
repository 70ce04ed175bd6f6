"""Plant calibration from the paper's own measurements of the real robot
(docs/paper.md#d5-rotor-friction-and-the-calibration).

The paper gives Table 1's masses, lengths, inertias and stiffnesses but no friction and no
payload inertia. This module identifies what it can from measurements the paper reports, and
says how (never by tuning a parameter toward a result it is later compared with):

* **Payload inertia** `I_p` about the payload's centre, from section 4.1's second locked-rotor
  natural frequency with the payload (2.0 Hz), by root finding on
  `FlexibleJointArm.natural_frequencies`; the first frequency it then predicts is checked
  against the paper's 0.5 Hz (`payload_inertia_from_frequency`).
* **Ziegler-Nichols experiment** of section 4.2 on the simulated plant (Table 2's `K_u`,
  `P_u`): proportional control of one link angle, `u_i = K_p (theta_d,i - theta_i)` with
  `theta_d = 0`, the other joint's rotor held at zero by a stiff position loop
  `u_j = -k_hold phi_j` (section 4.2's "the other joint held";
  docs/paper.md#d6-table-2-ziegler-nichols-on-the-model). Two independent methods:
  `method="linear"` bisects `K_p` on the sign of the largest real part of the closed-loop
  eigenvalues (`arm.linearize`), `method="simulation"` integrates the nonlinear arm at 2 kHz
  (RK4, torque held per step, +-1 N m saturation) from a large initial spring deflection and
  bisects on whether the oscillation decays or is sustained/growing (`ziegler_nichols`).
  `actuator_hypothesis` fits one added actuator dynamic (transport delay or first-order lag)
  to `K_u,1` and reports how it predicts Table 2's other seven entries.
* **Rotor friction** (viscous `b`, Coulomb `F_c`, one value each for both rotors) from Fig. 3's
  three linear baselines with the payload (`fit_friction`): a grid over `(b, F_c)`, then
  Nelder-Mead on the squared log-ratio residuals of the two RMS values, subject to the
  pretuned PID diverging; residuals and sensitivities.

`calibrate()` runs everything (about 10-20 s on two cores) and returns a JSON-able
`Calibration`; `CALIBRATED` holds the plant values it produced.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from math import factorial
from typing import Any

import numpy as np

from neuroadaptive import _core, _tables
from neuroadaptive._progress import Progress
from neuroadaptive.experiment import (
    BARE_PLANT,
    CALIBRATED_PLANT,
    ExperimentConfig,
    Result,
    run_many,
)

__all__ = [
    "CALIBRATED",
    "CALIBRATED_RMS",
    "Calibration",
    "FrictionFit",
    "ZNResult",
    "actuator_hypothesis",
    "baseline_rms",
    "calibrate",
    "closed_loop_matrix",
    "damping_at",
    "filter_sensitivity",
    "fit_friction",
    "friction_grid",
    "make_arm",
    "payload_inertia_from_frequency",
    "simulate_p_loop",
    "ziegler_nichols",
    "zn_table",
]

#: The calibrated plant's three identified values, as `calibrate()` finds them (one viscous and
#: one Coulomb value for both rotors, and the payload inertia); the whole plant is
#: `neuroadaptive.paper.PLANTS["calibrated"]` (`neuroadaptive.experiment.CALIBRATED_PLANT`).
CALIBRATED: dict[str, float] = {"rotor_viscous": CALIBRATED_PLANT["rotor_viscous"][0],
                                "rotor_coulomb": CALIBRATED_PLANT["rotor_coulomb"][0],
                                "payload_inertia": CALIBRATED_PLANT["payload_inertia"]}

#: Fig. 3's two RMS values (deg, over three trials) on the plant `CALIBRATED` (the fit found
#: them within 2e-10 before the rational Coulomb curve and the in-house sin_cos moved the last
#: bits; re-pinned for both); residuals ln(model / paper): backstepping -1.227, tuned PID -0.541.
CALIBRATED_RMS: dict[str, float] = {"backstepping": 1.4651485305664897,
                                    "pid_tuned": 4.774802679679408}

FIG3: dict[str, Any] = dict(_tables.FIG3)
PLATFORM: dict[str, Any] = dict(_tables.PLATFORM)
TABLE2: dict[str, Any] = dict(_tables.TABLE2)

#: The Fig. 3 measurements the friction fit uses (deg, RMS over the trials compared).
FIG3_TARGETS = {"backstepping": float(FIG3["backstepping_rms_deg"]),
                "pid_tuned": float(FIG3["pid_tuned_rms_deg"])}

PAYLOAD_KG = float(PLATFORM["payload_kg"])
FAST_DT = 1.0 / float(PLATFORM["encoder_sample_hz"])
U_MAX = float(PLATFORM["torque_limit_Nm"])


def make_arm(payload: float = PAYLOAD_KG, **kwargs: Any) -> _core.FlexibleJointArm:
    """`FlexibleJointArm.paper(payload, **kwargs)`: Table 1's arm with the given plant keywords
    (`rotor_viscous`, `rotor_coulomb`, `payload_inertia`, ...). Without a payload
    (`payload == 0`) `payload_inertia` is dropped: no payload, no payload inertia."""
    if payload == 0.0:
        kwargs = {k: v for k, v in kwargs.items() if k != "payload_inertia"}
    return _core.FlexibleJointArm.paper(payload, **kwargs)


# ====================================================================== payload inertia


def payload_inertia_from_frequency(f_hz: float | None = None, *, mode: int = 1,
                                   payload: float = PAYLOAD_KG,
                                   bracket: tuple[float, float] = (0.0, 0.2)) -> float:
    """The payload's inertia about its centre (kg m^2) for which locked-rotor mode `mode`
    (0 = first, 1 = second) at theta = 0 has frequency `f_hz` (default: section 4.1's
    2.0 Hz with the 0.54 kg payload 0.175 m from joint 2).

    Method: Brent's root finding on `FlexibleJointArm.natural_frequencies()[mode] - f_hz`
    over `bracket` (the frequency falls monotonically with the inertia). Raises ValueError if
    the bracket holds no root (a point mass already gives 3.03 Hz for mode 1).
    """
    from scipy.optimize import brentq

    if f_hz is None:
        f_hz = float(PLATFORM["natural_frequencies_hz_with_payload"][mode])
    if not (math.isfinite(f_hz) and f_hz > 0):
        raise ValueError(f"f_hz: must be finite and > 0, got {f_hz!r}")
    if mode not in (0, 1):
        raise ValueError(f"mode: must be 0 or 1, got {mode!r}")

    def gap(ip: float) -> float:
        return float(make_arm(payload, payload_inertia=ip).natural_frequencies()[mode]) - f_hz

    lo, hi = bracket
    if gap(lo) * gap(hi) > 0:
        raise ValueError(f"f_hz: no payload inertia in {bracket} gives {f_hz} Hz for mode "
                         f"{mode} (range {gap(lo) + f_hz:.4g} .. {gap(hi) + f_hz:.4g} Hz)")
    return float(brentq(gap, lo, hi, xtol=1e-14, rtol=1e-14))


# ====================================================================== Ziegler-Nichols


@dataclass
class ZNResult:
    """The outcome of one Ziegler-Nichols experiment on one joint: ultimate gain `ku`
    (N m/rad), ultimate period `pu` (s), and how they were found."""

    ku: float
    pu: float
    joint: int
    method: str
    payload: float
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values."""
        return _plain(asdict(self))


def _pade(tau: float, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """State space (A, B, C, D) of the (order, order) Pade approximant of exp(-s tau)."""
    c = [factorial(2 * order - k) * factorial(order)
         / (factorial(2 * order) * factorial(k) * factorial(order - k)) for k in range(order + 1)]
    num = [c[k] * (-tau) ** k for k in range(order + 1)][::-1]
    den = [c[k] * tau**k for k in range(order + 1)][::-1]
    return _tf2ss(num, den)


def _tf2ss(num: Sequence[float], den: Sequence[float]
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`scipy.signal.tf2ss` for a proper SISO transfer function whose numerator and
    denominator have the same degree >= 1 and a nonzero leading coefficient (the Pade
    approximant's): its controller canonical form by the same operations, so the same bits,
    without importing scipy.signal (1.5 s of CPU, and scipy is no dependency of the package)."""
    n, d = np.asarray(num, dtype=float), np.asarray(den, dtype=float)
    if n.shape != d.shape or n.ndim != 1 or n.size < 2 or d[0] == 0:
        raise ValueError(f"_tf2ss: needs num and den of one length >= 2 and den[0] != 0, got "
                         f"{list(num)!r}, {list(den)!r}")
    n, d = n / d[0], d / d[0]
    k = d.size - 1
    a = np.vstack([-d[1:][None, :], np.eye(k - 1, k)])
    b = np.eye(k, 1)
    cc = (n[1:] - np.outer(n[:1], d[1:])).reshape(1, k)
    return a, b, cc, np.array([[n[0]]])


def _actuator(delay: float, lag: float, order: int):
    """Series actuator u = G_a(s) u_cmd: Pade delay then first-order lag 1/(1 + lag s)."""
    aa, ba, ca, da = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    blocks = []
    if delay > 0:
        blocks.append(_pade(delay, order))
    if lag > 0:
        blocks.append((np.array([[-1.0 / lag]]), np.array([[1.0 / lag]]), np.ones((1, 1)),
                       np.zeros((1, 1))))
    for a2, b2, c2, d2 in blocks:
        n1, n2 = aa.shape[0], a2.shape[0]
        aa = np.block([[aa, np.zeros((n1, n2))], [b2 @ ca, a2]])
        ba = np.vstack([ba, b2 @ da])
        ca = np.hstack([d2 @ ca, c2])
        da = d2 @ da
    return aa, ba, ca, da


def closed_loop_matrix(arm: _core.FlexibleJointArm, joint: int, kp: float, *,
                       hold_stiffness: float = 1000.0, delay: float = 0.0, lag: float = 0.0,
                       pade_order: int = 6) -> np.ndarray:
    """The linearised (at rest, theta = 0) closed loop of the Ziegler-Nichols experiment:
    `u_joint = -kp theta_joint` through the optional actuator (Pade `delay`, first-order
    `lag`), `u_other = -hold_stiffness phi_other`. States: the arm's 8, then the actuator's."""
    a, b = arm.linearize(np.zeros(8), np.zeros(2))
    other = 1 - joint
    a = a - hold_stiffness * np.outer(b[:, other], np.eye(8)[4 + other])
    bj = b[:, joint]
    c = np.eye(8)[joint]
    aa, ba, ca, da = _actuator(delay, lag, pade_order)
    n = aa.shape[0]
    top = np.hstack([a - kp * da[0, 0] * np.outer(bj, c), np.outer(bj, ca[0]) if n else
                     np.zeros((8, 0))])
    if not n:
        return top
    return np.vstack([top, np.hstack([-kp * np.outer(ba[:, 0], c), aa])])


def _least_stable(m: np.ndarray) -> complex:
    """The eigenvalue with the largest real part, leaving out exact zeros (a free rotor)."""
    ev = np.linalg.eigvals(m)
    ev = ev[np.abs(ev) > 1e-7]
    return complex(ev[np.argmax(ev.real)])


def _bisect(unstable: Callable[[float], bool], lo: float, hi: float, rtol: float) -> float:
    """Geometric bisection for the smallest gain in [lo, hi] at which `unstable` turns true
    (assumed false at lo, true at hi)."""
    while hi / lo > 1.0 + rtol:
        mid = math.sqrt(lo * hi)
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return math.sqrt(lo * hi)


def _scan_bracket(unstable: Callable[[float], bool], kp_range: tuple[float, float],
                  points: int) -> tuple[float, float] | None:
    """The first [lo, hi] of a geometric scan over `kp_range` where `unstable` turns true."""
    ks = np.geomspace(kp_range[0], kp_range[1], points)
    prev = ks[0]
    if unstable(prev):
        return None
    for k in ks[1:]:
        if unstable(float(k)):
            return float(prev), float(k)
        prev = float(k)
    return None


def _zn_linear(arm: _core.FlexibleJointArm, joint: int, kp_range: tuple[float, float],
               rtol: float, **loop: Any) -> tuple[float, float, dict[str, Any]]:
    def growth(kp: float) -> float:
        return _least_stable(closed_loop_matrix(arm, joint, kp, **loop)).real

    bracket = _scan_bracket(lambda k: growth(k) > 0, kp_range, 60)
    if bracket is None:
        return math.nan, math.nan, {"crossing": "none in kp_range"}
    ku = _bisect(lambda k: growth(k) > 0, *bracket, rtol)
    # The pair that crossed: the least stable 0.1 % above K_u (so that two pairs crossing at
    # nearly the same gain, as both link modes do near K_p = K, cannot tie), followed back
    # to its eigenvalue at K_u.
    above = _least_stable(closed_loop_matrix(arm, joint, ku * (1 + max(rtol, 1e-3)), **loop))
    ev = np.linalg.eigvals(closed_loop_matrix(arm, joint, ku, **loop))
    lam = complex(ev[np.argmin(np.abs(ev - above))])
    pu = 2 * math.pi / abs(lam.imag) if lam.imag else math.inf
    return ku, pu, {"eigenvalue_at_ku": [lam.real, lam.imag]}


def simulate_p_loop(arm: _core.FlexibleJointArm, joint: int, kp: float, *,
                    deflection: float = 0.1, duration: float = 20.0, dt: float = FAST_DT,
                    hold_stiffness: float = 1000.0, delay: float = 0.0, lag: float = 0.0,
                    u_max: float = U_MAX) -> np.ndarray:
    """The Ziegler-Nichols experiment in time: the nonlinear arm (RK4, torque held over each
    `dt`), link `joint` released from a spring deflection `deflection` (rad; rotor at 0, link
    at `deflection`, at rest), `u_joint = kp (0 - theta_joint)` computed every `dt` from the
    exact link angle, delayed by `round(delay / dt)` steps and passed through a first-order
    `lag` (exact discretisation), the other rotor held by `-hold_stiffness phi_other`; both
    torques saturated at `u_max`. Returns theta_joint at every step, shape (n + 1,)."""
    n = round(duration / dt)
    x = np.zeros(8)
    x[joint] = deflection
    other = 1 - joint
    d = max(0, round(delay / dt))
    buf = [0.0] * (d + 1)
    alpha = 1.0 - math.exp(-dt / lag) if lag > 0 else 1.0
    u_lag = 0.0
    u = np.zeros((1, 2))
    out = np.empty(n + 1)
    out[0] = x[joint]
    for k in range(n):
        buf[k % (d + 1)] = -kp * x[joint]
        cmd = buf[(k + 1) % (d + 1)] if d else buf[0]
        u_lag += alpha * (cmd - u_lag)
        u[0, joint] = min(max(u_lag, -u_max), u_max)
        u[0, other] = min(max(-hold_stiffness * x[4 + other], -u_max), u_max)
        x = arm.simulate(x, u, dt)[1]
        out[k + 1] = x[joint]
    return out


def _growth_rate(theta: np.ndarray, dt: float, window: float) -> float:
    """Log growth rate (1/s) of the oscillation amplitude: peak |theta| over the last
    `window` seconds against the same window ending half-way (so start-up transients have
    decayed in both)."""
    n = theta.size - 1
    w = max(2, round(window / dt))
    half = n // 2
    a1 = np.max(np.abs(theta[half - w + 1: half + 1]))
    a2 = np.max(np.abs(theta[n - w + 1:]))
    return math.log(a2 / a1) / ((n - half) * dt)


def _period(theta: np.ndarray, dt: float, window: float) -> float:
    """Mean period (s) from the upward zero crossings of theta (minus its mean) over the last
    `window` seconds, linearly interpolated."""
    tail = theta[-round(window / dt):]
    y = tail - tail.mean()
    idx = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    if idx.size < 2:
        return math.nan
    t = (idx + y[idx] / (y[idx] - y[idx + 1])) * dt
    return float(np.mean(np.diff(t)))


def _zn_simulation(arm: _core.FlexibleJointArm, joint: int, kp_range: tuple[float, float],
                   rtol: float, *, deflection: float, duration: float, window: float,
                   **loop: Any) -> tuple[float, float, dict[str, Any]]:
    runs: dict[float, float] = {}
    unstable_traces: dict[float, np.ndarray] = {}

    def unstable(kp: float) -> bool:
        theta = simulate_p_loop(arm, joint, kp, deflection=deflection, duration=duration,
                                **loop)
        runs[kp] = _growth_rate(theta, FAST_DT, window)
        grown = float(np.max(np.abs(theta[-round(window / FAST_DT):]))) > abs(deflection)
        if runs[kp] >= 0.0 or grown:
            unstable_traces[kp] = theta
            return True
        return False

    lo, hi = kp_range
    if unstable(lo) or not unstable(hi):
        return math.nan, math.nan, {"crossing": "none in kp_range", "runs": len(runs)}
    ku = _bisect(unstable, lo, hi, rtol)
    # The period of the just-unstable oscillation: the smallest unstable gain evaluated.
    k_hi = min(unstable_traces)
    pu = _period(unstable_traces[k_hi], FAST_DT, duration / 2)
    return ku, pu, {"runs": len(runs), "period_at_kp": k_hi,
                    "growth_rates": {f"{k:.5g}": v for k, v in sorted(runs.items())}}


def ziegler_nichols(arm_kwargs: dict[str, Any] | None = None, joint: int = 0,
                    method: str = "linear", *, payload: float = 0.0,
                    hold_stiffness: float = 1000.0, delay: float = 0.0, lag: float = 0.0,
                    kp_range: tuple[float, float] = (0.1, 10.0), rtol: float | None = None,
                    deflection: float = 0.1, duration: float = 12.0,
                    window: float = 2.5) -> ZNResult:
    """Section 4.2's Ziegler-Nichols experiment on joint `joint` (0 or 1) of the simulated arm
    `make_arm(payload, **arm_kwargs)`: the smallest proportional gain `K_u` at which the loop
    `u_joint = K_p (0 - theta_joint)` oscillates without decaying, and the period `P_u`.

    The other joint's rotor is held at zero by `u = -hold_stiffness phi` (1000 N m/rad: the
    locked-rotor limit to 1e-5 in K_u). Optional actuator dynamics between the P law and the
    rotor torque: a transport `delay` (s) and a first-order `lag` (s), both off by default.

    `method="linear"`: closed-loop eigenvalues of the arm linearised at rest
    (`closed_loop_matrix`; delay as a 6th-order Pade approximant); `K_u` by geometric
    bisection (`rtol`, default 1e-6) where the least-stable eigenvalue crosses the imaginary
    axis, `P_u = 2 pi / |Im|` of that eigenvalue.

    `method="simulation"`: `simulate_p_loop` for `duration` s from a spring deflection of
    `deflection` rad (the paper's "large initial spring deflection"); the oscillation is
    sustained or growing when the peak |theta| over the last `window` s is at least that of
    the window ending at `duration / 2`, or exceeds the initial deflection (a growing
    oscillation that the +-1 N m saturation turned into a limit cycle); geometric bisection
    over `kp_range` (stable at its low end, unstable at its high end; `rtol`, default 1e-2)
    on that classification; `P_u` from the zero crossings in the second half of the run at
    the smallest unstable gain evaluated.
    """
    if joint not in (0, 1):
        raise ValueError(f"joint: must be 0 or 1, got {joint!r}")
    arm = make_arm(payload, **(arm_kwargs or {}))
    loop = {"hold_stiffness": hold_stiffness, "delay": delay, "lag": lag}
    t0 = time.perf_counter()
    if method == "linear":
        ku, pu, details = _zn_linear(arm, joint, kp_range, rtol or 1e-6, **loop)
    elif method == "simulation":
        ku, pu, details = _zn_simulation(arm, joint, kp_range, rtol or 1e-2,
                                         deflection=deflection, duration=duration,
                                         window=window, **loop)
    else:
        raise ValueError(f"method: must be 'linear' or 'simulation', got {method!r}")
    details.update(loop, seconds=time.perf_counter() - t0)
    return ZNResult(ku=ku, pu=pu, joint=joint, method=method, payload=payload, details=details)


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


#: Table 2's ultimate gains and periods: (payload kg, joint) -> (Ku, Pu). Pu,2 with the payload
#: is printed 4.2 s; the same row's Ti,2 = 0.21 and Td,2 = 0.053 follow from 0.42 s.
TABLE2_ZN = {
    (0.0, 0): (TABLE2["pid_pretuned"]["Ku"][0], TABLE2["pid_pretuned"]["Pu_s"][0]),
    (0.0, 1): (TABLE2["pid_pretuned"]["Ku"][1], TABLE2["pid_pretuned"]["Pu_s"][1]),
    (PAYLOAD_KG, 0): (TABLE2["pid_tuned"]["Ku"][0], TABLE2["pid_tuned"]["Pu_s"][0]),
    (PAYLOAD_KG, 1): (TABLE2["pid_tuned"]["Ku"][1], TABLE2["pid_tuned"]["Pu_s"][1]),
}
#: The reading of Table 2's Pu,2 with the payload that its own Ti,2 and Td,2 imply (s).
PU2_PAYLOAD_FROM_TI_TD = 0.42


def damping_at(arm_kwargs: dict[str, Any] | None, joint: int, kp: float, *,
               payload: float = 0.0, hold_stiffness: float = 1000.0) -> dict[str, Any]:
    """The least-damped oscillatory mode of the linearised P loop at gain `kp` (setup of
    `ziegler_nichols`): eigenvalue, period (s), damping ratio and the amplitude ratio over
    one period, `exp(Re * period)` (1 = sustained)."""
    m = closed_loop_matrix(make_arm(payload, **(arm_kwargs or {})), joint, kp,
                           hold_stiffness=hold_stiffness)
    ev = np.linalg.eigvals(m)
    ev = ev[ev.imag > 1e-6]
    lam = complex(ev[np.argmax(ev.real)])
    period = 2 * math.pi / lam.imag
    return {"kp": kp, "eigenvalue": [lam.real, lam.imag], "period_s": period,
            "damping_ratio": -lam.real / abs(lam),
            "amplitude_ratio_per_period": math.exp(lam.real * period)}


def zn_table(arm_kwargs: dict[str, Any] | None = None, *,
             methods: Sequence[str] = ("linear", "simulation"),
             **zn: Any) -> list[dict[str, Any]]:
    """Table 2's Ziegler-Nichols columns on the model: `K_u`, `P_u` for both joints, without
    and with the 0.54 kg payload, by each of `methods`, beside the paper's values and the
    relative residuals `model / paper - 1`. `arm_kwargs` are the plant keywords (friction,
    payload inertia); `zn` goes to `ziegler_nichols`."""
    rows = []
    for (payload, joint), (ku_p, pu_p) in TABLE2_ZN.items():
        for method in methods:
            r = ziegler_nichols(arm_kwargs, joint, method, payload=payload, **zn)
            row = {"joint": joint + 1, "payload_kg": payload, "method": method,
                   "Ku": r.ku, "Pu_s": r.pu, "paper_Ku": ku_p, "paper_Pu_s": pu_p,
                   "Ku_residual": r.ku / ku_p - 1.0, "Pu_residual": r.pu / pu_p - 1.0,
                   "seconds": r.details["seconds"]}
            if payload > 0 and joint == 1:
                row["Pu_residual_vs_0.42s"] = r.pu / PU2_PAYLOAD_FROM_TI_TD - 1.0
            rows.append(row)
    return rows


def actuator_hypothesis(kind: str = "delay", arm_kwargs: dict[str, Any] | None = None,
                        *, bracket: tuple[float, float] = (1e-3, 2.0),
                        tolerance: float = 0.15) -> dict[str, Any]:
    """Tests one added actuator dynamic as the explanation of Table 2's low `K_u,1`.

    `kind="delay"` (transport delay tau, s, as a 6th-order Pade approximant) or `"lag"`
    (first-order lag 1/(1 + T s), s): the one parameter is fitted, on the linear
    Ziegler-Nichols analysis, to the single measurement `K_u,1 = 0.875` without payload (a
    12-point geometric scan of `bracket`, then Brent's method at the first sign change); the
    same model then *predicts* the other seven Table 2 entries (`P_u,1`; `K_u,2`, `P_u,2`;
    the payload row). Returns the fitted value (None when no value in `bracket` reaches
    0.875; then the scan's smallest `K_u,1` is reported), the predictions with their relative
    residuals, and `explains`: whether every prediction lies within `tolerance` of the paper
    (for `P_u,2` with the payload, the nearer of the printed 4.2 s and 0.42 s). Also, as
    `fitted_to_Pu1`, the value that reproduces `P_u,1 = 1.6 s` instead and the `K_u,1` it
    gives.
    """
    from scipy.optimize import brentq

    if kind not in ("delay", "lag"):
        raise ValueError(f"kind: must be 'delay' or 'lag', got {kind!r}")
    target = TABLE2_ZN[(0.0, 0)][0]

    def actuator(v: float) -> dict[str, float]:
        return {"delay": v if kind == "delay" else 0.0, "lag": v if kind == "lag" else 0.0}

    def ku1(v: float) -> float:
        a = actuator(v)
        return ziegler_nichols(arm_kwargs, 0, "linear", payload=0.0, delay=a["delay"],
                               lag=a["lag"]).ku

    scan = [(float(v), ku1(float(v))) for v in np.geomspace(*bracket, 12)]
    out: dict[str, Any] = {"kind": kind, "fitted_to": "Ku,1 = 0.875 (no payload)",
                           "scan": [{"value_s": v, "Ku1": k} for v, k in scan]}
    value = None
    for (v0, k0), (v1, k1) in zip(scan, scan[1:], strict=False):
        if math.isfinite(k0) and math.isfinite(k1) and (k0 - target) * (k1 - target) <= 0:
            value = float(brentq(lambda v: ku1(v) - target, v0, v1, xtol=1e-7))
            break
    # The other way round: the value that reproduces P_u,1 = 1.6 s, and the K_u,1 it gives.
    pu_target = TABLE2_ZN[(0.0, 0)][1]

    def pu1(v: float) -> float:
        a = actuator(v)
        return ziegler_nichols(arm_kwargs, 0, "linear", payload=0.0, delay=a["delay"],
                               lag=a["lag"]).pu

    pus = [(v, pu1(v)) for v, _ in scan]
    for (v0, p0), (v1, p1) in zip(pus, pus[1:], strict=False):
        if math.isfinite(p0) and math.isfinite(p1) and (p0 - pu_target) * (p1 - pu_target) <= 0:
            vp = float(brentq(lambda v: pu1(v) - pu_target, v0, v1, xtol=1e-7))
            k = ku1(vp)
            out["fitted_to_Pu1"] = {"value_s": vp, "Ku1": k, "Ku1_residual": k / target - 1.0}
            break
    if value is None:
        finite = [k for _, k in scan if math.isfinite(k)]
        out.update(value_s=None, explains=False,
                   smallest_Ku1=min(finite) if finite else None,
                   predictions=[])
        return out
    rows = zn_table(arm_kwargs, methods=("linear",), **actuator(value))
    ok = True
    for row in rows:
        pu_res = row["Pu_residual"]
        if "Pu_residual_vs_0.42s" in row:
            pu_res = min(pu_res, row["Pu_residual_vs_0.42s"], key=abs)
        ok = ok and abs(row["Ku_residual"]) <= tolerance and abs(pu_res) <= tolerance
    out.update(value_s=value, predictions=rows, explains=bool(ok))
    return out


# ====================================================================== friction from Fig. 3


def _configs(b: float, fc: float, ip: float, names: Sequence[str],
             **cfg: Any) -> list[ExperimentConfig]:
    """Fig. 3's baselines on the first calibration's family: no friction, an ideal drive
    (`BARE_PLANT`), then one viscous and one Coulomb value for both rotors."""
    from neuroadaptive.paper import baseline

    plant = {**BARE_PLANT, "rotor_viscous": b, "rotor_coulomb": fc, "payload_inertia": ip}
    return [baseline(n, **{**plant, **cfg}) for n in names]


def _summarise(r: Result) -> dict[str, Any]:
    """RMS over the completed trials (sqrt of the mean squared trial RMS, deg), per trial,
    and whether the run diverged."""
    rms = float(np.sqrt(np.mean(r.rms_deg**2))) if r.trials else math.nan
    return {"rms_deg": math.nan if r.diverged else rms, "trial_rms_deg": r.rms_deg.tolist(),
            "diverged": bool(r.diverged), "diverged_at_s": r.diverged_at[0] if r.diverged_at
            else None}


def baseline_rms(rotor_viscous: float, rotor_coulomb: float, payload_inertia: float, *,
                 trials: int = 3, names: Sequence[str] = ("backstepping", "pid_tuned",
                                                          "pid_pretuned"),
                 **cfg: Any) -> dict[str, dict[str, Any]]:
    """Fig. 3's linear baselines (`paper.baseline`) on the plant with rotor friction
    `b phi' + F_c tanh(phi' / 0.05)` (both rotors) and payload inertia `payload_inertia`:
    for each name, the RMS error over `trials` trials (deg; NaN if it diverged), the per-trial
    RMS and the divergence. `cfg` overrides other `ExperimentConfig` fields (e.g.
    `filter_omega_f`). Runs in parallel (`run_many`)."""
    results = run_many(_configs(rotor_viscous, rotor_coulomb, payload_inertia, names, **cfg),
                       trials)
    return {n: _summarise(r) for n, r in zip(names, results, strict=True)}


def _residuals(out: dict[str, dict[str, Any]],
               targets: dict[str, float] | None = None) -> dict[str, float]:
    """Log-ratio residuals ln(model / paper) of the two Fig. 3 RMS values."""
    return {n: math.log(out[n]["rms_deg"] / t) if out[n]["rms_deg"] > 0 else math.nan
            for n, t in (targets or FIG3_TARGETS).items()}


def _objective(out: dict[str, dict[str, Any]], targets: dict[str, float] | None = None) -> float:
    r = _residuals(out, targets)
    s = sum(v * v for v in r.values())
    return s if math.isfinite(s) else math.inf


@dataclass
class FrictionFit:
    """Rotor friction identified from Fig. 3: the values, the residuals at them, the method,
    the grid evaluated and the sensitivities."""

    values: dict[str, float]
    residuals: dict[str, float]
    objective: float
    constrained: bool
    feasible: bool
    method: str
    rms_at_fit: dict[str, dict[str, Any]]
    grid: list[dict[str, Any]]
    refinement: dict[str, Any]
    sensitivity: dict[str, Any]
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values."""
        return _plain(asdict(self))


#: The default (b, F_c) grid of `fit_friction` (N m s/rad, N m).
GRID_B = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)
GRID_FC = (0.0, 0.025, 0.05, 0.075, 0.1, 0.2)
BASELINE_NAMES = ("backstepping", "pid_tuned", "pid_pretuned")


def _point(b: float, fc: float, out: dict[str, dict[str, Any]],
           targets: dict[str, float] | None = None) -> dict[str, Any]:
    """One evaluated (b, F_c): objective, residuals, RMS, and the two feasibility facts."""
    pre = out.get("pid_pretuned")
    return {"b": b, "fc": fc, "objective": _objective(out, targets),
            "residuals": _residuals(out, targets),
            "stable": not (out["backstepping"]["diverged"] or out["pid_tuned"]["diverged"]),
            "pretuned_diverged": None if pre is None else bool(pre["diverged"]), "rms": out}


def _feasible(pt: dict[str, Any], constrained: bool) -> bool:
    return bool(pt["stable"] and (not constrained or pt["pretuned_diverged"]))


def friction_grid(payload_inertia: float, *, grid_b: Sequence[float] = GRID_B,
                  grid_fc: Sequence[float] = GRID_FC, trials: int = 3,
                  **cfg: Any) -> list[dict[str, Any]]:
    """Fig. 3's three baselines at every point of `grid_b x grid_fc` (one parallel
    `run_many`): per point the objective of `fit_friction`, its residuals, the RMS values,
    whether the backstepping and tuned PID stay stable and whether the pretuned PID
    diverges."""
    pts = [(float(b), float(fc)) for fc in grid_fc for b in grid_b]
    n = len(BASELINE_NAMES)
    cfgs = [c for b, fc in pts for c in _configs(b, fc, payload_inertia, BASELINE_NAMES, **cfg)]
    results = run_many(cfgs, trials)
    return [_point(b, fc, {nm: _summarise(r) for nm, r in
                           zip(BASELINE_NAMES, results[i * n:(i + 1) * n], strict=True)})
            for i, (b, fc) in enumerate(pts)]


def fit_friction(payload_inertia: float, *, constrained: bool = True,
                 grid: list[dict[str, Any]] | None = None, trials: int = 3,
                 refine: bool = True, max_evaluations: int = 20,
                 targets: dict[str, float] | None = None, sensitivity: bool = True,
                 **cfg: Any) -> FrictionFit:
    """Identifies the rotor viscous friction `b` and Coulomb level `F_c` (one value each for
    both rotors: Fig. 3 gives two numbers and one qualitative observation, too few for per-
    joint values) from Fig. 3's linear baselines with the 0.54 kg payload.

    Objective: `S = ln(RMS_bs / 5.0)^2 + ln(RMS_PID,tuned / 8.2)^2`, the RMS taken over the
    `trials` (3, the trials Fig. 3 shows) of `paper.baseline(...)` runs (sqrt of the mean
    squared trial RMS, with RMS = sqrt(mean(e1^2 + e2^2))); the backstepping and the tuned PID
    must not diverge. With `constrained=True` the pretuned PID must also diverge within the
    same trials (Fig. 3's dashed line). Method: every point of the grid `friction_grid` (or
    the given `grid`), then Nelder-Mead from the best feasible grid point on `S` plus a
    penalty of 10 at infeasible points (at most `max_evaluations` evaluations; b, F_c >= 0);
    the best feasible point evaluated is the fit. Then central-difference sensitivities of
    both RMS values to b and F_c and the singular values of the log-residual Jacobian. The
    encoders make S rough at the 0.1 level on scales below about 0.005 in b or F_c, so the
    refinement stops there. `targets` replaces Fig. 3's {"backstepping": 5.0,
    "pid_tuned": 8.2} (e.g. the other RMS reading, times sqrt 2); `sensitivity=False` skips
    the sensitivities.
    """
    from scipy.optimize import minimize

    t0 = time.perf_counter()
    if grid is None:
        grid = friction_grid(payload_inertia, trials=trials, **cfg)
    if targets is not None:
        grid = [_point(g["b"], g["fc"], g["rms"], targets) for g in grid]
    names = BASELINE_NAMES if constrained else BASELINE_NAMES[:2]
    feasible = [g for g in grid if _feasible(g, constrained)]
    start = min(feasible or grid, key=lambda g: (g["objective"], g["b"], g["fc"]))
    best = dict(start)
    evaluations: list[dict[str, Any]] = []

    def penalised(p: np.ndarray) -> float:
        b, fc = float(p[0]), float(p[1])
        if b < 0 or fc < 0:
            return 1e3 + 10 * (abs(min(b, 0)) + abs(min(fc, 0)))
        pt = _point(b, fc, baseline_rms(b, fc, payload_inertia, trials=trials, names=names,
                                        **cfg), targets)
        ok = _feasible(pt, constrained)
        evaluations.append({"b": b, "fc": fc, "objective": pt["objective"], "feasible": ok})
        if ok and pt["objective"] < best["objective"]:
            best.clear()
            best.update(pt)
        return pt["objective"] if ok else min(pt["objective"], 1e3) + 10.0

    refinement: dict[str, Any] = {"start": {"b": start["b"], "fc": start["fc"],
                                            "objective": start["objective"]}}
    if refine and math.isfinite(start["objective"]):
        db = max(0.02, 0.25 * start["b"])
        dfc = max(0.01, 0.25 * start["fc"])
        simplex = np.array([[start["b"], start["fc"]], [start["b"] + db, start["fc"]],
                            [start["b"], start["fc"] + dfc]])
        res = minimize(penalised, simplex[0], method="Nelder-Mead",
                       options={"initial_simplex": simplex, "maxfev": max_evaluations,
                                "xatol": 5e-3, "fatol": 1e-2})
        refinement.update(nelder_mead=str(res.message), evaluations=evaluations)
    b, fc = best["b"], best["fc"]
    sens = (_sensitivity(b, fc, payload_inertia, trials, best["rms"], **cfg) if sensitivity
            else {})
    doc = (fit_friction.__doc__ or "").split("\n\n")
    return FrictionFit(
        values={"rotor_viscous": b, "rotor_coulomb": fc, "payload_inertia": payload_inertia},
        residuals=best["residuals"], objective=best["objective"], constrained=constrained,
        feasible=_feasible(best, constrained),
        method=" ".join(doc[1].split()) if len(doc) > 1 else "",
        rms_at_fit=best["rms"], grid=[{k: g[k] for k in ("b", "fc", "objective", "stable",
                                                          "pretuned_diverged")}
                                      | {n: g["rms"][n]["rms_deg"] for n in g["rms"]}
                                      for g in grid],
        refinement=refinement, sensitivity=sens, seconds=time.perf_counter() - t0)


def _sensitivity(b: float, fc: float, ip: float, trials: int, at: dict[str, Any],
                 **cfg: Any) -> dict[str, Any]:
    """d RMS / d b and d RMS / d F_c (deg per unit, central differences) of both baselines
    at (b, fc), whether the pretuned PID still diverges at each perturbed point, and the
    singular values of the Jacobian of the log residuals in (b, F_c)."""
    hb, hf = max(0.02, 0.1 * b), max(0.005, 0.1 * fc)
    pts = [(b + hb, fc), (max(b - hb, 0.0), fc), (b, fc + hf), (b, max(fc - hf, 0.0))]
    names = BASELINE_NAMES
    cfgs = [c for p in pts for c in _configs(p[0], p[1], ip, names, **cfg)]
    res = run_many(cfgs, trials)
    outs = [{n: _summarise(r) for n, r in zip(names, res[3 * i:3 * i + 3], strict=True)}
            for i in range(len(pts))]
    d: dict[str, Any] = {"steps": {"b": hb, "fc": hf}, "points": []}
    jac = np.full((2, 2), math.nan)
    for j, n in enumerate(FIG3_TARGETS):
        up_b, dn_b, up_f, dn_f = (o[n]["rms_deg"] for o in outs)
        db = (up_b - dn_b) / (pts[0][0] - pts[1][0])
        df = (up_f - dn_f) / (pts[2][1] - pts[3][1])
        d[f"d_{n}_rms_d_b"] = db
        d[f"d_{n}_rms_d_fc"] = df
        rms = at[n]["rms_deg"] if n in at else math.nan
        jac[j] = (db / rms, df / rms)
    for p, o in zip(pts, outs, strict=True):
        d["points"].append({"b": p[0], "fc": p[1], **{n: o[n]["rms_deg"] for n in names},
                            "pid_pretuned_diverged": o["pid_pretuned"]["diverged"]})
    if np.all(np.isfinite(jac)):
        sv = np.linalg.svd(jac, compute_uv=False)
        d["log_residual_jacobian"] = jac.tolist()
        d["singular_values"] = sv.tolist()
        d["condition_number"] = float(sv[0] / sv[1]) if sv[1] > 0 else math.inf
    return d


def filter_sensitivity(values: dict[str, float], *, trials: int = 3,
                       omegas: Sequence[float] = (25.0 * math.pi, 50.0 * math.pi)
                       ) -> list[dict[str, Any]]:
    """Fig. 3's baselines at the plant `values` with the velocity filter's omega_f at each of
    `omegas` (rad/s): the formula's 25 pi (12.5 Hz, the default) and the text's 25 Hz
    (50 pi). Reported, never fitted."""
    out = []
    for w in omegas:
        r = baseline_rms(values["rotor_viscous"], values["rotor_coulomb"],
                         values["payload_inertia"], trials=trials, filter_omega_f=w)
        out.append({"filter_omega_f": w, "cutoff_hz": w / (2 * math.pi),
                    **{n: {k: v[k] for k in ("rms_deg", "diverged", "trial_rms_deg")}
                       for n, v in r.items()}})
    return out


# ====================================================================== everything


@dataclass
class Calibration:
    """Everything `calibrate()` found: the plant `values` (the default-preset candidates), and
    per step its method, results and residuals against the paper."""

    values: dict[str, float]
    payload_inertia: dict[str, Any]
    friction: FrictionFit
    friction_unconstrained: FrictionFit
    friction_other_rms_reading: dict[str, Any]
    ziegler_nichols: dict[str, Any]
    filter_sensitivity: list[dict[str, Any]]
    seconds: float
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values (NaN and infinity become None)."""
        return _plain(asdict(self))


def _payload_inertia_report() -> dict[str, Any]:
    f2 = float(PLATFORM["natural_frequencies_hz_with_payload"][1])
    f1_paper = float(PLATFORM["natural_frequencies_hz_with_payload"][0])
    ip = payload_inertia_from_frequency(f2, mode=1)
    f = make_arm(payload_inertia=ip).natural_frequencies()
    point = make_arm(payload_inertia=0.0).natural_frequencies()
    return {
        "value_kg_m2": ip,
        "method": "Brent root of natural_frequencies(theta2=0, locked rotors)[1] - 2.0 Hz in "
                  "the payload's inertia about its centre (0.54 kg, 0.175 m from joint 2)",
        "measurement_hz": f2, "frequencies_hz": f.tolist(),
        "check_first_mode": {"model_hz": float(f[0]), "paper_hz": f1_paper,
                             "residual": float(f[0]) / f1_paper - 1.0},
        "point_mass_frequencies_hz": point.tolist(),
        "radius_of_gyration_m": math.sqrt(ip / PAYLOAD_KG),
    }


def calibrate(progress: bool = False, *, trials: int = 3) -> Calibration:
    """Runs the whole calibration (about 10-20 s on two cores):

    1. payload inertia from section 4.1's 2.0 Hz (`payload_inertia_from_frequency`);
    2. rotor friction from Fig. 3 with that payload inertia (`fit_friction`, constrained by
       the pretuned PID's divergence; the unconstrained fit is kept for comparison);
    3. Table 2's Ziegler-Nichols experiment on the calibrated plant, linear and simulated
       (`zn_table`), the viscous-friction independence of the model's K_u, and the
       delay / lag hypotheses (`actuator_hypothesis`);
    4. the baselines' sensitivity to the velocity filter's omega_f (`filter_sensitivity`).
    """
    t0 = time.perf_counter()
    with Progress(7, "calibrate", progress, unit="step") as bar:
        return _calibrate(bar, t0, trials)


def _calibrate(bar: Progress, t0: float, trials: int) -> Calibration:
    ip_report = _payload_inertia_report()
    ip = ip_report["value_kg_m2"]
    bar.advance(note=f"payload inertia I_p = {ip:.6f} kg m^2 (from 2.0 Hz)")
    grid = friction_grid(ip, trials=trials)
    fit = fit_friction(ip, constrained=True, grid=grid, trials=trials)
    bar.advance(note=f"constrained fit b = {fit.values['rotor_viscous']:.4f}, "
                f"F_c = {fit.values['rotor_coulomb']:.4f}, S = {fit.objective:.3f}")
    free = fit_friction(ip, constrained=False, grid=grid, trials=trials)
    bar.advance(note=f"unconstrained fit b = {free.values['rotor_viscous']:.4f}, "
                f"F_c = {free.values['rotor_coulomb']:.4f}, S = {free.objective:.3f}")
    root2 = math.sqrt(2.0)
    other = {}
    for name, flag in (("constrained", True), ("unconstrained", False)):
        f = fit_friction(ip, constrained=flag, grid=grid, trials=trials, refine=False,
                         sensitivity=False,
                         targets={k: v * root2 for k, v in FIG3_TARGETS.items()})
        other[name] = {"grid_best": f.values, "residuals": f.residuals,
                       "objective": f.objective}
    other["note"] = ("Fig. 3's RMS read as the mean over 2N samples (ours / sqrt 2): targets "
                     "7.07 and 11.6 deg in our reading; grid only, no refinement")
    bar.advance(note="the other RMS reading")
    values = dict(fit.values)
    plant = {"rotor_viscous": values["rotor_viscous"], "rotor_coulomb": values["rotor_coulomb"],
             "payload_inertia": ip}
    table = zn_table(plant)
    independence = [
        {"rotor_viscous": b, **{k: v for k, v in ziegler_nichols(
            {"rotor_viscous": b}, 0, "linear").to_dict().items() if k in ("ku", "pu")}}
        for b in (0.01, 0.1, 0.3, 1.0, 3.0)]
    point_mass = [ziegler_nichols({**plant, "payload_inertia": 0.0}, j, "linear",
                                  payload=PAYLOAD_KG).to_dict() for j in (0, 1)]
    at_paper_ku = [{"joint": j + 1, "payload_kg": p,
                    **damping_at(plant, j, ku, payload=p)}
                   for (p, j), (ku, _) in TABLE2_ZN.items()]
    bar.advance(note="Ziegler-Nichols (linear and simulated)")
    hyps = [actuator_hypothesis(k, plant) for k in ("delay", "lag")]
    bar.advance(note="actuator hypotheses")
    filt = filter_sensitivity(values, trials=trials)
    bar.advance(note="velocity filter sensitivity")
    zn = {
        "setup": "u_i = Kp (0 - theta_i) on link i (exact angle, 2 kHz, +-1 N m), other "
                 "rotor held by u_j = -1000 phi_j; linear: eigenvalue bisection at rest; "
                 "simulation: nonlinear RK4 from a 0.1 rad spring deflection, 12 s, "
                 "sustained/growing if the last 2.5 s peak >= the peak of the 2.5 s ending "
                 "at 6 s, or above the initial deflection; bisection to 1 %",
        "table": table, "viscous_independence_joint1_no_payload": independence,
        "point_mass_payload_linear": point_mass, "hypotheses": hyps,
        "least_damped_mode_at_paper_Ku": at_paper_ku,
    }
    notes = [
        "Reduced model: K_u = K = 4 N m/rad exactly for either joint, with or without "
        "payload, whatever the rotor friction (b > 0); P_u = 1 / (a locked-rotor link "
        "frequency): the rotor decouples at K_p = K and the links oscillate undamped.",
        "No single transport delay or first-order lag explains Table 2: fitted to K_u,1 they "
        "predict the other entries badly (see hypotheses).",
        "The pretuned-PID divergence needs low friction; the two RMS values need high "
        "friction: no (b, F_c) matches all three Fig. 3 observations.",
    ]
    return Calibration(values=values, payload_inertia=ip_report, friction=fit,
                       friction_unconstrained=free, friction_other_rms_reading=other,
                       ziegler_nichols=zn,
                       filter_sensitivity=filt, seconds=time.perf_counter() - t0, notes=notes)
