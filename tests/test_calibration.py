"""Plant calibration: Ziegler-Nichols on the model, payload inertia from
section 4.1's 2.0 Hz, friction from Fig. 3.

References independent of the module: a linear model of the P loop assembled here from
Table 1 and eqs. (51)-(52) (body-by-body mass matrix, as in test_plant.py), the closed-form
fact that the crossing sits at K_p = K with the locked-rotor period, scipy's expm for the time
response, and the paper's reported numbers.
"""

import json
import math

import neuroadaptive as na
import numpy as np
import pytest
import scipy.linalg
from neuroadaptive import calibration as cal

# Table 1
L1, LC1, LC2 = 0.343, 0.159, 0.055
M1, M2 = 1.51, 0.87326
I1, I2 = 39170.18e-6, 8082.84e-6
J = np.array([0.0111, 0.0085])
K = 4.0
HOLD = 1000.0


def mass_matrix0(mp=0.0, dp=0.175, ip=0.0):
    """M(theta2 = 0) summed body by body (link 1, link 2, payload)."""
    m11 = I1 + M1 * LC1**2
    m12 = m22 = 0.0
    for m, d, i in ((M2, LC2, I2), (mp, dp, ip)):
        m11 += i + m * (L1 + d) ** 2
        m12 += i + m * (d**2 + L1 * d)
        m22 += i + m * d**2
    return np.array([[m11, m12], [m12, m22]])


def p_loop_matrix(joint, kp, b, mp=0.0, ip=0.0):
    """Linear closed loop of eqs. (51)-(52) at rest: M th'' = K (phi - th),
    J phi'' = u - b phi' - K (phi - th), u_joint = -kp th_joint, u_other = -HOLD phi_other."""
    minv = np.linalg.inv(mass_matrix0(mp, ip=ip))
    a = np.zeros((8, 8))
    a[0:2, 2:4] = np.eye(2)
    a[4:6, 6:8] = np.eye(2)
    a[2:4, 0:2] = -minv * K
    a[2:4, 4:6] = minv * K
    a[6:8, 0:2] = np.diag(K / J)
    a[6:8, 4:6] = -np.diag(K / J)
    a[6:8, 6:8] = -np.diag(b / J)
    other = 1 - joint
    a[6 + joint, joint] -= kp / J[joint]
    a[6 + other, 4 + other] -= HOLD / J[other]
    return a


def reference_zn(joint, b, mp=0.0, ip=0.0):
    """K_u by bisection on the largest real part of eig(p_loop_matrix), and P_u."""

    def growth(kp):
        return np.max(np.linalg.eigvals(p_loop_matrix(joint, kp, b, mp, ip)).real)

    lo, hi = 1.0, 8.0
    assert growth(lo) < 0 < growth(hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if growth(mid) > 0 else (mid, hi)
    ev = np.linalg.eigvals(p_loop_matrix(joint, hi * (1 + 1e-6), b, mp, ip))
    lam = ev[np.argmax(ev.real)]
    return hi, 2 * np.pi / abs(lam.imag)


def locked_rotor_hz(mp=0.0, ip=0.0):
    w2 = np.linalg.eigvals(np.linalg.solve(mass_matrix0(mp, ip=ip), K * np.eye(2))).real
    return np.sort(np.sqrt(w2)) / (2 * np.pi)


# ------------------------------------------------------------------ Ziegler-Nichols


def test_linear_and_simulated_zn_agree_for_joint1_without_payload():
    kw = {"rotor_viscous": cal.CALIBRATED["rotor_viscous"]}
    lin = cal.ziegler_nichols(kw, 0, "linear")
    sim = cal.ziegler_nichols(kw, 0, "simulation")
    assert abs(sim.ku / lin.ku - 1) < 0.05
    assert abs(sim.pu / lin.pu - 1) < 0.05
    # ... and both at the model's crossing, K_p = K = 4, P_u = 1.497 s
    # (docs/paper.md#d6-table-2-ziegler-nichols-on-the-model), far from Table 2's K_u,1 = 0.875
    # (P_u,1 = 1.6 s).
    assert abs(sim.ku - 4.0) < 0.1 and abs(sim.pu - 1.497) < 0.02
    assert sim.ku / 0.875 > 4


@pytest.mark.parametrize("b", [0.05, 0.5, 2.0])
@pytest.mark.parametrize("joint", [0, 1])
def test_linear_zn_matches_an_independent_linear_model(b, joint):
    ku_ref, pu_ref = reference_zn(joint, b)
    r = cal.ziegler_nichols({"rotor_viscous": b}, joint, "linear")
    assert r.ku == pytest.approx(ku_ref, rel=1e-4)
    assert r.pu == pytest.approx(pu_ref, rel=1e-4)


@pytest.mark.parametrize("b", [0.01, 0.3, 3.0])
def test_crossing_at_kp_equal_k_with_the_locked_rotor_period_whatever_the_friction(b):
    # docs/paper.md#d6-table-2-ziegler-nichols-on-the-model: at K_p = K the driven rotor decouples
    # (J phi'' + b phi' + K phi = 0) and the links oscillate undamped at the locked-rotor
    # frequencies; above K, joint 2 loses the fast mode, joint 1 the slow one (for b >= 0.3; with b
    # = 0.01 both pairs cross at K and the fast one grows faster just above it, so P_u is only
    # approximately a period).
    f = locked_rotor_hz()
    for joint, period in ((0, 1 / f[0]), (1, 1 / f[1])):
        r = cal.ziegler_nichols({"rotor_viscous": b}, joint, "linear")
        assert r.ku == pytest.approx(K, rel=1e-4)  # the 1000 N m/rad hold: not quite locked
        if b < 0.1:
            assert min(abs(r.pu * f - 1)) < 3e-3
        else:
            assert r.pu == pytest.approx(period, rel=2e-4)
    assert 1 / f[0] == pytest.approx(1.497, abs=1e-3)
    # With a point-mass payload: 1 / 0.513 Hz = 1.949 s
    # (docs/paper.md#d6-table-2-ziegler-nichols-on-the-model).
    r = cal.ziegler_nichols({"rotor_viscous": b}, 0, "linear", payload=0.54)
    assert r.ku == pytest.approx(K, rel=1e-4)
    if b >= 0.1:
        assert r.pu == pytest.approx(1 / locked_rotor_hz(0.54)[0], rel=2e-4)
        assert r.pu == pytest.approx(1.949, abs=2e-3)


def test_simulated_p_loop_follows_the_linear_closed_loop():
    # Small deflection: the nonlinear RK4 loop against expm of the independent linear model
    # (the torque is held over each 0.5 ms step, hence the loose tolerance).
    b, kp, x0 = 0.3, 2.0, 1e-3
    arm = cal.make_arm(0.0, rotor_viscous=b)
    theta = cal.simulate_p_loop(arm, 0, kp, deflection=x0, duration=2.0)
    a = p_loop_matrix(0, kp, b)
    t = np.arange(theta.size) * 5e-4
    idx = np.arange(0, theta.size, 200)
    x = np.zeros(8)
    x[0] = x0
    ref = np.array([(scipy.linalg.expm(a * t[i]) @ x)[0] for i in idx])
    np.testing.assert_allclose(theta[idx], ref, atol=0.01 * x0)


def test_simulated_classification_below_and_above_the_crossing():
    arm = cal.make_arm(0.0, rotor_viscous=0.3)
    below = cal.simulate_p_loop(arm, 0, 0.9 * K, duration=12.0)
    above = cal.simulate_p_loop(arm, 0, 1.1 * K, duration=12.0)
    assert cal._growth_rate(below, 5e-4, 2.5) < 0 and np.abs(below[-5000:]).max() < 0.1
    assert np.abs(above[-5000:]).max() > 0.1  # grown past the initial deflection


def test_no_delay_or_lag_explains_table2():
    plant = dict(cal.CALIBRATED)
    for kind in ("delay", "lag"):
        h = cal.actuator_hypothesis(kind, plant)
        # No value up to 2 s brings K_u,1 down to 0.875 ...
        assert h["value_s"] is None and h["explains"] is False
        assert h["smallest_Ku1"] > 1.0
        # ... and the value that gives P_u,1 = 1.6 s leaves K_u,1 above 3.5 (paper 0.875).
        assert 0.02 < h["fitted_to_Pu1"]["value_s"] < 0.1
        assert h["fitted_to_Pu1"]["Ku1"] > 3.5


# ------------------------------------------------------------------ payload inertia


def test_payload_inertia_from_the_two_hertz_measurement():
    ip = cal.payload_inertia_from_frequency(2.0)
    f = cal.make_arm(0.54, payload_inertia=ip).natural_frequencies()
    assert f[1] == pytest.approx(2.0, abs=1e-9)
    # Independent model (payload as its own body): the same 2.0 Hz.
    np.testing.assert_allclose(locked_rotor_hz(0.54, ip), f, rtol=1e-9)
    # About 0.027 kg m^2 (docs/paper.md#d1-natural-frequencies-and-the-payload-inertia); radius of
    # gyration 0.22 m: large for 0.54 kg (a 0.77 m bar) but physically possible.
    assert 0.025 < ip < 0.028
    assert 0.15 < math.sqrt(ip / 0.54) < 0.3
    # The check: the first frequency it predicts against the paper's 0.5 Hz.
    assert abs(f[0] / 0.5 - 1) < 0.03
    assert ip == pytest.approx(cal.CALIBRATED["payload_inertia"], rel=1e-12)


def test_no_payload_means_no_payload_inertia():
    f = cal.make_arm(0.0, payload_inertia=0.03).natural_frequencies()
    np.testing.assert_allclose(f, locked_rotor_hz(), rtol=1e-10)


# ------------------------------------------------------------------ friction from Fig. 3


def test_calibrated_plant_reproduces_the_fit_and_the_pretuned_divergence():
    out = cal.baseline_rms(**cal.CALIBRATED)
    assert out["pid_pretuned"]["diverged"]  # Fig. 3's dashed line
    assert not out["backstepping"]["diverged"] and not out["pid_tuned"]["diverged"]
    for name, rms in cal.CALIBRATED_RMS.items():
        assert out[name]["rms_deg"] == pytest.approx(rms, rel=1e-6)
    # The reported residuals against Fig. 3's 5.0 and 8.2 deg (ln model / paper).
    assert math.log(out["backstepping"]["rms_deg"] / 5.0) == pytest.approx(-1.227, abs=2e-3)
    assert math.log(out["pid_tuned"]["rms_deg"] / 8.2) == pytest.approx(-0.541, abs=2e-3)
    # Same robot model in an ExperimentConfig run.
    r = na.run(na.paper.baseline("backstepping", plant="calibrated"), trials=3)
    rms = math.sqrt(np.mean(r.rms_deg**2))
    assert rms == pytest.approx(out["backstepping"]["rms_deg"], rel=1e-12)
    # The stored value, re-pinned for the rational Coulomb curve and the in-house sin_cos.
    assert rms == pytest.approx(cal.CALIBRATED_RMS["backstepping"], rel=1e-12)


def test_reduced_fit_lands_on_calibrated_at_the_feasibility_boundary():
    ip = cal.CALIBRATED["payload_inertia"]
    grid = cal.friction_grid(ip, grid_b=(0.05, 0.08, 0.11), grid_fc=(0.06, 0.07, 0.08))
    fit = cal.fit_friction(ip, grid=grid, refine=False)
    assert fit.feasible and fit.constrained
    assert abs(fit.values["rotor_viscous"] - cal.CALIBRATED["rotor_viscous"]) < 0.03
    assert abs(fit.values["rotor_coulomb"] - cal.CALIBRATED["rotor_coulomb"]) < 0.01
    # More friction (b + 0.02 or F_c + 10 %) and the pretuned PID no longer diverges: the
    # constraint, not the RMS residuals, decides the friction level.
    more_b, _, more_fc, _ = fit.sensitivity["points"]
    assert not more_b["pid_pretuned_diverged"] and not more_fc["pid_pretuned_diverged"]
    # Both RMS values rise with F_c: more Coulomb friction would shrink the residuals.
    assert fit.sensitivity["d_backstepping_rms_d_fc"] > 0
    assert fit.sensitivity["d_pid_tuned_rms_d_fc"] > 0
    json.dumps(fit.to_dict(), allow_nan=False)


def test_unconstrained_friction_cannot_match_both_rms_values_with_a_diverging_pretuned_pid():
    # At the unconstrained fit both Fig. 3 RMS values come within 25 %, and the pretuned PID
    # is stable.
    out = cal.baseline_rms(0.458984375, 0.2015625, cal.CALIBRATED["payload_inertia"])
    assert abs(math.log(out["backstepping"]["rms_deg"] / 5.0)) < 0.25
    assert abs(math.log(out["pid_tuned"]["rms_deg"] / 8.2)) < 0.25
    assert not out["pid_pretuned"]["diverged"]


# ------------------------------------------------------------------ API


def test_results_are_json_able():
    r = cal.ziegler_nichols(None, 1, "linear", payload=0.54)
    json.dumps(r.to_dict(), allow_nan=False)
    d = cal.damping_at(cal.CALIBRATED, 0, 0.875)
    assert 0 < d["damping_ratio"] < 0.01 and 0.9 < d["amplitude_ratio_per_period"] < 1


@pytest.mark.parametrize("call, name", [
    (lambda: cal.ziegler_nichols(None, 2), "joint"),
    (lambda: cal.ziegler_nichols(None, 0, "eyeball"), "method"),
    (lambda: cal.actuator_hypothesis("friction"), "kind"),
    (lambda: cal.payload_inertia_from_frequency(5.0), "f_hz"),
    (lambda: cal.payload_inertia_from_frequency(-1.0), "f_hz"),
    (lambda: cal.payload_inertia_from_frequency(2.0, mode=2), "mode"),
])
def test_bad_arguments_raise_value_error_naming_them(call, name):
    with pytest.raises(ValueError, match=name):
        call()


@pytest.mark.parametrize("order", [1, 2, 6])
def test_the_pade_state_space_is_scipys_tf2ss_bit_for_bit(order):
    # _pade forms tf2ss's controller canonical form itself (scipy.signal is no dependency and
    # costs 1.5 s to import in reproduce): the same matrices, bit for bit, so the linearised
    # Table 2 rows keep their numbers.
    from math import factorial

    from scipy.signal import tf2ss

    for tau in (1e-6, 5e-4, 1.37e-3, 0.02, 0.9, 7.0):
        c = [factorial(2 * order - k) * factorial(order)
             / (factorial(2 * order) * factorial(k) * factorial(order - k))
             for k in range(order + 1)]
        num = [c[k] * (-tau) ** k for k in range(order + 1)][::-1]
        den = [c[k] * tau**k for k in range(order + 1)][::-1]
        for want, got in zip(tf2ss(num, den), cal._pade(tau, order), strict=True):
            assert got.dtype == want.dtype and got.shape == want.shape
            assert got.tobytes() == want.tobytes()
    with pytest.raises(ValueError, match="den"):
        cal._tf2ss([1.0, 2.0], [0.0, 1.0])
