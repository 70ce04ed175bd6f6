"""Sensors and actuators: the velocity filter (section 4.1), encoders, torque saturation.

The filter's reference is scipy's own bilinear transform of the continuous transfer function
s wf^2 / (s^2 + 2 zeta wf s + wf^2) and scipy.signal.freqz, not the library's coefficients.
"""

import neuroadaptive as na
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

WF, ZETA, DT = 25 * np.pi, 0.707, 1 / 2000


def reference_filter(wf=WF, zeta=ZETA, dt=DT):
    return scipy.signal.bilinear([wf**2, 0.0], [1.0, 2 * zeta * wf, wf**2], fs=1 / dt)


def test_defaults_are_the_papers():
    f = na.VelocityFilter()
    assert f.omega_f == pytest.approx(25 * np.pi, rel=1e-15)
    assert f.zeta == 0.707
    assert f.dt == 1 / 2000


@pytest.mark.parametrize(
    "wf,zeta,dt", [(WF, ZETA, DT), (50 * np.pi, 0.5, 1e-3), (200.0, 1.2, 2e-4)]
)
def test_coefficients_are_the_bilinear_transform(wf, zeta, dt):
    b, a = na.VelocityFilter(wf, zeta, dt).coefficients
    b_ref, a_ref = reference_filter(wf, zeta, dt)
    np.testing.assert_allclose(b, b_ref, rtol=1e-12, atol=1e-12 * np.abs(b_ref).max())
    np.testing.assert_allclose(a, a_ref, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("freq", [0.5, 2.0, 5.0, 12.5, 30.0, 100.0, 400.0])
def test_frequency_response_of_a_simulated_sinusoid(freq):
    """Feed sin(2 pi f t) sampled at 2 kHz, drop 1 s of transient (the slowest pole decays
    as exp(-zeta wf t), e^-55 after 1 s), fit a sin + b cos over a whole number of periods,
    and compare with the exact discrete response H(exp(i w dt)) from scipy.signal.freqz."""
    f = na.VelocityFilter(WF, ZETA, DT)
    periods = max(4, int(np.ceil(freq)))
    n_fit = int(round(periods / freq / DT))
    n_skip = int(1.0 / DT)
    k = np.arange(n_skip + n_fit)
    w = 2 * np.pi * freq
    y = f.filter(np.sin(w * k * DT))[n_skip:]
    kk = k[n_skip:]
    basis = np.column_stack([np.sin(w * kk * DT), np.cos(w * kk * DT)])
    (s, c), *_ = np.linalg.lstsq(basis, y, rcond=None)
    measured = complex(s, c)  # y = |H| sin(w t + arg H) = Re(H) sin + Im(H) cos
    b_ref, a_ref = reference_filter()
    _, h = scipy.signal.freqz(b_ref, a_ref, worN=[w * DT])
    h = complex(h[0])
    assert abs(measured - h) < 1e-8 * abs(h), (measured, h)
    assert abs(f.frequency_response(freq) - h) < 1e-12 * abs(h)


@pytest.mark.parametrize("freq,tol", [(0.5, 1e-5), (2.0, 1e-4), (12.5, 2e-3)])
def test_discrete_response_approaches_the_continuous_filter(freq, tol):
    """Tustin warps frequency by tan(w dt / 2) / (w dt / 2): small at the arm's frequencies."""
    s = 2j * np.pi * freq
    hc = s * WF**2 / (s**2 + 2 * ZETA * WF * s + WF**2)
    hd = na.VelocityFilter().frequency_response(freq)
    assert abs(hd - hc) / abs(hc) < tol


def test_ramp_gives_its_slope_and_reset_gives_rest():
    f = na.VelocityFilter()
    f.reset(0.4)
    assert f.update(0.4) == 0.0
    y = f.filter(0.4 + 1.5 * DT * np.arange(1, 4001))
    assert abs(y[-1] - 1.5) < 1e-9
    # filter() continues from the current state, exactly like update().
    g = na.VelocityFilter()
    x = np.sin(np.arange(100) * 0.01)
    ys = [g.update(v) for v in x]
    h = na.VelocityFilter()
    np.testing.assert_array_equal(h.filter(x[:50]), ys[:50])
    np.testing.assert_array_equal(h.filter(x[50:]), ys[50:])


def test_filter_against_scipy_lfilter():
    x = np.random.default_rng(0).normal(size=500).cumsum() * 1e-3
    b, a = reference_filter()
    np.testing.assert_allclose(
        na.VelocityFilter().filter(x), scipy.signal.lfilter(b, a, x), atol=1e-12
    )


@pytest.mark.parametrize(
    "args,name",
    [
        ((0.0, ZETA, DT), "omega_f"),
        ((-1.0, ZETA, DT), "omega_f"),
        ((np.pi / DT, ZETA, DT), "omega_f"),
        ((WF, 0.0, DT), "zeta"),
        ((WF, np.nan, DT), "zeta"),
        ((WF, ZETA, 0.0), "dt"),
        ((WF, ZETA, -DT), "dt"),
        ((WF, ZETA, np.inf), "dt"),
    ],
)
def test_filter_bad_parameters(args, name):
    with pytest.raises(ValueError, match=f"^{name}:"):
        na.VelocityFilter(*args)


def test_filter_bad_inputs():
    f = na.VelocityFilter()
    with pytest.raises(ValueError, match="^x:"):
        f.update(np.nan)
    with pytest.raises(ValueError, match="^x:"):
        f.filter(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="^x:"):
        f.filter([0.0, np.inf])
    with pytest.raises(ValueError, match="^x0:"):
        f.reset(np.inf)


# ------------------------------------------------------------------ encoders


def test_paper_encoders():
    assert na.Encoder().counts_per_rev == 4096
    assert na.Encoder.paper_link().counts_per_rev == 4096
    assert na.Encoder.paper_rotor(0).counts_per_rev == 4096 * 100
    assert na.Encoder.paper_rotor(1).counts_per_rev == 4096 * 80
    assert na.Encoder().resolution == pytest.approx(2 * np.pi / 4096, rel=1e-15)
    with pytest.raises(ValueError, match="^joint:"):
        na.Encoder.paper_rotor(2)


@pytest.mark.parametrize("counts", [4096, 4096 * 80, 1000])
def test_quantisation_error_bounds(counts):
    q = 2 * np.pi / counts
    angles = np.random.default_rng(1).uniform(-4, 4, 10_000)
    nearest = na.Encoder(counts, "nearest").quantize(angles)
    floor = na.Encoder(counts, "floor").quantize(angles)
    np.testing.assert_allclose(nearest, np.round(angles / q) * q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(floor, np.floor(angles / q) * q, rtol=0, atol=1e-15)
    assert np.max(np.abs(nearest - angles)) <= 0.5 * q * (1 + 1e-9)
    assert np.all((angles - floor >= -1e-15) & (angles - floor < q * (1 + 1e-9)))
    # Round-to-nearest is unbiased, floor is biased by half a count.
    assert abs(np.mean(nearest - angles)) < 0.02 * q
    assert abs(np.mean(angles - floor) - 0.5 * q) < 0.02 * q
    np.testing.assert_array_equal(na.Encoder(counts, "off").quantize(angles), angles)


def test_quantize_keeps_shapes_and_scalars():
    e = na.Encoder()
    q = e.quantize(0.001)
    assert isinstance(q, float) and q == pytest.approx(2 * np.pi / 4096)
    assert e.quantize(np.zeros((3, 4))).shape == (3, 4)
    assert repr(e) == "Encoder(counts_per_rev=4096, mode='nearest')"


def test_encoder_bad_inputs():
    with pytest.raises(ValueError, match="^counts_per_rev:"):
        na.Encoder(0)
    with pytest.raises(ValueError, match="^counts_per_rev:"):
        na.Encoder(np.nan)
    with pytest.raises(ValueError, match="^mode:"):
        na.Encoder(4096, "ceil")
    with pytest.raises(ValueError, match="^angle:"):
        na.Encoder().quantize(np.nan)
    with pytest.raises(ValueError, match="^angle:"):
        na.Encoder().quantize([0.0, np.inf])


# ------------------------------------------------------------------ saturation


def test_saturation_matches_numpy_clip():
    u = np.random.default_rng(2).normal(scale=2.0, size=(100, 2))
    np.testing.assert_array_equal(na.saturate(u), np.clip(u, -1.0, 1.0))
    np.testing.assert_array_equal(na.saturate(u, 0.3), np.clip(u, -0.3, 0.3))
    assert na.saturate(-5.0) == -1.0
    assert na.saturate(0.25) == 0.25


@settings(max_examples=30, deadline=None)
@given(u_max=st.one_of(st.floats(max_value=0.0), st.just(float("nan")), st.just(float("inf"))))
def test_saturation_bad_limit(u_max):
    with pytest.raises(ValueError, match="^u_max:"):
        na.saturate([0.5, 2.0], u_max)


def test_saturation_rejects_non_finite_torque():
    with pytest.raises(ValueError, match="^u:"):
        na.saturate([0.5, np.nan])
