"""The linearised fast loop (`neuroadaptive.fastloop`) against the nonlinear core: the decay
of the flexible arm's 2.6 Hz mode in a simulation at rest, and the phases the weight update
sees (docs/paper.md#r4-the-long-run)."""

import math

import numpy as np
import pytest
from neuroadaptive import _core, fastloop, paper
from scipy.signal import butter, hilbert, sosfiltfilt

# The sister robot's rotor friction, where the loop's filter decides the mode's stability.
HEAVY = {"plant": "calibrated", "rotor_viscous": (4.0, 1.5), "rotor_coulomb": (0.0, 0.0)}


def _mode(cfg):
    """The eigenvalue of the linearised loop nearest the 2.65 Hz mode."""
    ev = fastloop.learning_response(cfg, [1.0])["eigenvalues"]
    return ev[np.argmin(np.abs(ev.imag - 2 * math.pi * 2.65))]


def _simulated_decay(cfg) -> float:
    """The decay rate (1/s) of joint 2's 2-3.4 Hz envelope, the core's RK4 plant and 2 kHz
    loop released from a small displacement at rest (no trajectory, no encoders)."""
    cfg = cfg.replace(network=False, amplitude_deg=(0.0, 0.0), encoders=False)
    sim = _core.Simulation(cfg.build_arm(), cfg.core_config())
    x = np.zeros(8)
    x[1] = x[5] = 1e-4  # theta_2, phi_2
    sim.set_state(x)
    _, trace = sim.run_trial(1)
    t, theta2 = trace["t"], trace["theta"][:, 1]
    band = sosfiltfilt(butter(4, [2.0, 3.4], btype="band", fs=2000, output="sos"), theta2)
    keep = (t > 3) & (t < 15)
    return float(np.polyfit(t[keep], np.log(np.abs(hilbert(band))[keep]), 1)[0])


@pytest.mark.parametrize("hz", [12.5, 18.75, 25.0])
def test_the_linear_mode_decays_as_the_simulated_arm(hz):
    cfg = paper.variant(paper.experiment(4, **HEAVY), "robust", filter_hz=hz)
    mode = _mode(cfg)
    assert abs(mode.imag / (2 * math.pi) - 2.65) < 0.02
    assert mode.real == pytest.approx(_simulated_decay(cfg), abs=0.015)
    # The lower the cutoff, the less damped: unstable at section 4.1's formula's 12.5 Hz.
    assert (mode.real > 0) == (hz == 12.5)


def test_the_update_descends_at_the_trajectory_and_not_at_the_mode():
    cfg = paper.variant(paper.experiment(4, **HEAVY), "robust", filter_hz=12.5)
    r = fastloop.learning_response(cfg, [0.05, 0.15, 2.65])
    phase = np.degrees(np.angle(r["learning"]))
    # u_kj -> z_3j (what u_kj learns from): within 90 deg at the trajectory's frequencies,
    # past it at the mode (the values R4 reports).
    assert phase[:2, 4, 0] == pytest.approx([-19, -25], abs=1)
    assert phase[:2, 5, 1] == pytest.approx([-8, -12], abs=1)
    assert phase[2, 4, 0] == pytest.approx(94, abs=1)
    assert phase[2, 5, 1] == pytest.approx(108, abs=1)
    assert abs(r["learning"][2, 5, 1]) == pytest.approx(8.1, abs=0.05)
    # Without the network's own filter or a link error, the outputs learn from zeta itself.
    assert np.array_equal(r["learning"], r["zeta"])


def test_the_link_error_and_the_networks_filter_change_what_is_learned_only():
    base = paper.variant(paper.experiment(4, **HEAVY), "robust")
    ref = fastloop.learning_response(base, [0.05, 2.65])
    linked = fastloop.learning_response(base.replace(link_error=0.3), [0.05, 2.65])
    assert np.array_equal(linked["zeta"], ref["zeta"])  # the loop is the same
    assert np.allclose(linked["learning"][:, 4:], ref["zeta"][:, 4:] + 0.3 * ref["zeta"][:, :2])
    assert np.array_equal(linked["learning"][:, :4], ref["learning"][:, :4])
    own = fastloop.learning_response(base.replace(network_filter_omega_f=base.filter_omega_f),
                                     [0.05, 2.65])
    # Its own filter at the loop's cutoff reads the same estimates (more states, same loop).
    assert np.allclose(own["learning"], ref["learning"], rtol=1e-9, atol=1e-12)
    # Its filter is not fed back: the loop's eigenvalues stay, its own poles are far left.
    assert own["eigenvalues"].real.max() == pytest.approx(ref["eigenvalues"].real.max())
    # The period's mean (50 Hz, h = 20 ms): h / 2 of delay, -9.5 deg at the 2.65 Hz mode,
    # a gain of sinc(f h), and nothing of the network's own rate.
    mean = fastloop.learning_response(base.replace(mean_error=True), [0.05, 2.65, 50.0])
    point = fastloop.learning_response(base, [0.05, 2.65, 50.0])
    ratio = mean["learning"][1] / point["learning"][1]
    assert np.allclose(np.degrees(np.angle(ratio)), -180 * 2.65 * 0.02)
    assert np.allclose(abs(ratio), np.sinc(2.65 * 0.02))
    assert np.allclose(mean["learning"][2], 0, atol=1e-15)
    assert np.array_equal(mean["zeta"], point["zeta"])
    with pytest.raises(ValueError, match="flexible"):
        fastloop.fast_loop(paper.experiment(4).replace(controller="pid"))
