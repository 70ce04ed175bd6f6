"""The fast loop linearised at rest: what a weight update of the network acts through.

The delta rule (36) moves the network's output u_k by -gamma ||phi||^2 zeta_u (the network
holds mu_k = -phi w, eq. 30), so it descends on a component of the error only where the
transfer from u_k to the error it learns from has a phase within +-90 deg (the
positive-real condition of gradient updates through a dynamic system: the filtered-x LMS
condition). `learning_response` gives that transfer, from each u_kj to every error of
eq. (59) and to the error each output learns from, so the condition can be read off at the
trajectory's frequencies and at the flexible arm's modes (docs/paper.md#r4-the-long-run).

The model: eqs. (51)-(52) linearised at theta = phi = 0 by the core
(`FlexibleJointArm.linearize`), section 4.1's velocity filter in continuous form on the four
angles (exact velocities with `ideal_velocities`), the feedback of eqs. (56)-(58) with the
desired trajectory at rest, and the network's own filter for the errors the network samples
when it has one (`network_filter_omega_f`); with `mean_error`, the mean over the network
period that ends at each sample, whose response is (1 - e^(-s h)) / (s h): a delay of h / 2
and a zero at every multiple of the network's rate. No hold, no encoders, no saturation;
case 1 (identical stiffness) only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from neuroadaptive.experiment import ExperimentConfig

__all__ = ["fast_loop", "learning_response"]

#: theta_1, theta_2, phi_1, phi_2 and their rates in the arm's state (theta, theta', phi, phi').
_ANGLES = (0, 1, 4, 5)
_RATES = (2, 3, 6, 7)


def _velocity_filter(a: np.ndarray, omega: float, zeta: float) -> list[np.ndarray]:
    """Appends section 4.1's filter, omega^2 s / (s^2 + 2 zeta omega s + omega^2), on each of
    the four angles to the state matrix `a` (in place of its trailing zero block); returns the
    rows (over the whole state) that read the four estimates."""
    n = a.shape[0]
    rows = []
    for c, angle in enumerate(_ANGLES):
        i, j = n - 8 + 2 * c, n - 7 + 2 * c
        a[i, j] = 1.0
        a[j, angle] += omega**2
        a[j, i] -= omega**2
        a[j, j] -= 2.0 * zeta * omega
        rows.append(np.eye(n)[j])
    return rows


def fast_loop(cfg: ExperimentConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """`cfg`'s fast loop linearised at rest: `x' = A x + B u_k`, `zeta = C x`, and `L x` the
    errors the six outputs learn from (`C` with u_k's rows z_3 + c z_1 under `link_error`, read
    through the network's own filter when it has one). The state is the arm's 8, the loop's
    filter's 8, then the network filter's 8. Returns (A, B, C, L); B has one column per joint."""
    if cfg.plant != "flexible" or cfg.controller != "backstepping":
        raise ValueError("fast_loop: needs plant='flexible' and controller='backstepping', "
                         f"got plant={cfg.plant!r}, controller={cfg.controller!r}")
    if cfg.stiffness_case != "identical":
        raise ValueError("fast_loop: eqs. (56)-(58), stiffness_case='identical', only")
    arm_a, arm_b = cfg.build_arm().linearize(np.zeros(8), np.zeros(2))
    own = cfg.network_filter_omega_f
    n = 8 + (0 if cfg.ideal_velocities else 8) + (8 if own is not None else 0)
    a = np.zeros((n, n))
    a[:8, :8] = arm_a
    eye = np.eye(n)
    if cfg.ideal_velocities:
        loop = [eye[k] for k in _RATES]
    else:
        rows = _velocity_filter(a[:16, :16], cfg.filter_omega_f, cfg.filter_zeta)
        loop = [np.pad(r, (0, n - r.size)) for r in rows]
    net = loop
    if own is not None:
        net = _velocity_filter(a, own, cfg.filter_zeta)

    def errors(rates: list[np.ndarray]) -> np.ndarray:
        """zeta = [z_1, z_2, z_3] (eqs. 2, 56-58, theta_d = 0) from the velocity estimates."""
        lam, g1, g2 = (np.asarray(getattr(cfg, k)) for k in ("lambda_", "g1", "g2"))
        z1 = [lam[j] * eye[_ANGLES[j]] + rates[j] for j in range(2)]
        z2 = [eye[_ANGLES[2 + j]] - (eye[_ANGLES[j]] - g1[j] * z1[j]) for j in range(2)]
        z3 = [rates[2 + j] - (rates[j] - z1[j] - g2[j] * z2[j]) for j in range(2)]
        return np.array([*z1, *z2, *z3])

    c = errors(loop)
    g3 = np.asarray(cfg.g3)
    feedback = np.array([-(c[2 + j] + g3[j] * c[4 + j]) for j in range(2)])  # eq. (58)
    a[:8] += arm_b @ feedback
    b = np.zeros((n, 2))
    b[:8] = arm_b
    learn = errors(net)
    if cfg.link_error is not None:
        learn[4:6] += cfg.link_error * learn[0:2]
    return a, b, c, learn


def learning_response(cfg: ExperimentConfig, freqs_hz: Sequence[float]) -> dict[str, np.ndarray]:
    """The frequency response of `fast_loop(cfg)` from u_kj: `"zeta"` (len(freqs), 6, 2), each
    error of eq. (59) per unit of u_kj, and `"learning"` the same for the errors the outputs
    learn from (through the period's mean with `mean_error`); complex, so `np.angle` gives the
    phase the update sees, within +-90 deg where it descends. `"eigenvalues"` are A's, the
    loop's stability at rest."""
    a, b, c, learn = fast_loop(cfg)
    n = a.shape[0]
    h = 1.0 / cfg.frequency_hz
    out = {"zeta": [], "learning": []}
    for f in freqs_hz:
        s = 2j * np.pi * float(f)
        x = np.linalg.solve(s * np.eye(n) - a, b)
        mean = (1.0 - np.exp(-s * h)) / (s * h) if cfg.mean_error and f != 0 else 1.0
        out["zeta"].append(c @ x)
        out["learning"].append(mean * (learn @ x))
    return {"zeta": np.array(out["zeta"]), "learning": np.array(out["learning"]),
            "eigenvalues": np.linalg.eigvals(a)}
