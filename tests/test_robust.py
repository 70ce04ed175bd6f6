"""Robust weight updates: each modification against a numpy transcription of its formula (one
update, cell by cell), their invariants (deadzone, projection bound, smoothing conserves the
output), bad values, the named variants, the drift metrics and the long-run study.
"""

from __future__ import annotations

import json
import math
from concurrent.futures import ThreadPoolExecutor

import neuroadaptive as na
import numpy as np
import pytest
from neuroadaptive import longrun, paper
from neuroadaptive.experiment import drift_summary
from neuroadaptive.sweep import UNCERTAIN

LOWER, UPPER = np.zeros(3), np.ones(3)


def small(layers: int = 24, memory: int = 1 << 18, outputs: int = 2) -> na.Cmac:
    c = na.Cmac(LOWER, UPPER, outputs=outputs, layers=layers, quantization=10, memory=memory,
                norm=0.1, seed=3)
    w = 0.2 * np.sin(0.37 * np.arange(memory * outputs)).reshape(memory, outputs)
    c.weights = w
    return c


def phi_of(c: na.Cmac, x: np.ndarray) -> np.ndarray:
    """Dense basis: c per layer on its cell (2c on a cell two layers hit)."""
    phi = np.zeros(c.memory)
    np.add.at(phi, c.active(x), c.basis_value)
    return phi


def sigma_step(c: na.Cmac, x: np.ndarray, zeta: np.ndarray, gamma: float,
               leak: float) -> np.ndarray:
    """W + gamma (phi zeta^T - leak W) on the active cells (eqs. 36 / 12)."""
    w = c.weights
    phi = phi_of(c, x)
    on = phi > 0
    out = w.copy()
    out[on] = w[on] + gamma * (np.outer(phi[on], zeta) - leak * w[on])
    return out


X = np.array([0.31, 0.62, 0.77])
ZETA = np.array([0.5, -1.25])


def test_every_modification_is_exported():
    assert na.ROBUST_MODIFICATIONS == ("sigma", "e_mod", "deadzone", "projection", "smoothing",
                                       "output_smoothing", "normalized", "error_normalized",
                                       "credit", "anti_windup", "learning_error_normalized",
                                       "output_error_normalized")
    assert tuple(na.ROBUST_MODIFICATIONS) == tuple(na._core.ROBUST_MODIFICATIONS)


def test_sigma_keyword_is_the_default_bit_for_bit():
    a, b = small(), small()
    a.delta_update(X, ZETA, 0.2, 0.3)
    b.delta_update(X, ZETA, 0.2, 0.3, robust="sigma")
    assert np.array_equal(a.weights, b.weights)
    want = sigma_step(small(), X, ZETA, 0.2, 0.3)
    np.testing.assert_allclose(a.weights, want, rtol=0, atol=1e-15)


def test_e_mod_leaks_by_the_error_norm():
    c = small()
    want = sigma_step(c, X, ZETA, 0.2, 0.3 * np.linalg.norm(ZETA))
    c.delta_update(X, ZETA, 0.2, 0.3, robust="e_mod")
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)


def test_deadzone_changes_nothing_below_its_threshold():
    c = small()
    before = c.weights
    norm = float(np.linalg.norm(ZETA))
    c.delta_update(X, ZETA, 0.2, 0.3, robust="deadzone", deadzone=norm * 1.0001)
    assert np.array_equal(c.weights, before)
    c.delta_update(X, ZETA, 0.2, 0.3, robust="deadzone", deadzone=norm * 0.9999)
    np.testing.assert_allclose(c.weights, sigma_step(small(), X, ZETA, 0.2, 0.3), atol=1e-15)
    # Every rule: below the threshold no weight moves, whatever the history.
    for rule in na.UPDATE_RULES:
        c = small()
        lr = na.Learner(rule, c, robust="deadzone", deadzone=10.0)
        before = c.weights
        for t in range(5):
            lr.update(X * (0.5 + 0.1 * t), ZETA * (1 + t), 0.2, 0.3, 0.02)
        assert np.array_equal(c.weights, before), rule


def test_projection_is_the_clipped_step_and_never_leaves_the_bound():
    c = small()
    want = np.clip(sigma_step(c, X, 100 * ZETA, 1.0, 0.0), -0.05, 0.05)
    touched = phi_of(c, X) > 0
    c.delta_update(X, 100 * ZETA, 1.0, 0.0, robust="projection", w_max=0.05)
    np.testing.assert_allclose(c.weights[touched], want[touched], atol=1e-15)
    rng = np.random.default_rng(0)
    for rule in ("delta", "adams_bashforth_3"):
        c = small()
        c.clear_weights()
        lr = na.Learner(rule, c, robust="projection", w_max=0.05)
        for _ in range(200):
            lr.update(rng.random(3), 50 * rng.standard_normal(2), 1.0, 0.0, 1.0)
            assert c.max_abs_weight <= 0.05
        assert c.max_abs_weight == 0.05


def neighbour_pairs(c: na.Cmac, x: np.ndarray) -> list[tuple[int, int]]:
    """Ring pairs (l, l + delta) whose active hypercubes overlap by more than half a cell along
    every input, from the geometry in real numbers; delta minimises the circular offset
    distance summed over the inputs."""
    m, d = c.layers, c.displacement.astype(int)
    cost = [sum(min(t * di % m, m - t * di % m) for di in d) for t in range(1, m // 2 + 1)]
    delta = 1 + int(np.argmin(cost))
    o = c.offsets
    q = c.quantization
    lo = (np.floor(q * x[None, :] + o) - o) / q  # lower corners, (m, n)
    pairs = []
    for a in range(m if 2 * delta != m else delta):
        b = (a + delta) % m
        if np.all(np.abs(lo[a] - lo[b]) < 0.5 / q):
            pairs.append((a, b))
    return pairs


def test_smoothing_matches_the_laplacian_of_the_neighbour_pairs():
    c = small()
    cells = c.active(X)
    assert len(set(cells.tolist())) == c.layers  # no collision at this input
    w = c.weights
    pairs = neighbour_pairs(c, X)
    assert 3 < len(pairs) < c.layers
    grad = np.zeros_like(w)
    for a, b in pairs:
        diff = w[cells[a]] - w[cells[b]]
        grad[cells[a]] += diff
        grad[cells[b]] -= diff
    gamma, nu, s = 0.2, 0.01, 0.5
    want = sigma_step(c, X, ZETA, gamma, nu) - gamma * s * grad
    c.delta_update(X, ZETA, gamma, nu, robust="smoothing", smoothing=s)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)


def test_smoothing_conserves_the_output_and_pulls_neighbours_together():
    c = small()
    y0 = c.output(X)
    pairs = neighbour_pairs(c, X)
    cells = c.active(X)

    def cost(w: np.ndarray) -> float:
        return 0.5 * sum(float(np.sum((w[cells[a]] - w[cells[b]]) ** 2)) for a, b in pairs)

    j0 = cost(c.weights)
    for _ in range(50):
        c.delta_update(X, np.zeros(2), 0.5, 0.0, robust="smoothing", smoothing=0.2)
    np.testing.assert_allclose(c.output(X), y0, rtol=0, atol=1e-13)
    assert cost(c.weights) < 0.05 * j0


def test_output_smoothing_penalises_the_change_between_samples():
    c = small()
    x0, x1 = X, X + np.array([0.013, -0.008, 0.004])
    gamma, nu, s = 0.2, 0.01, 3.0
    c.delta_update(x0, ZETA, gamma, nu, robust="output_smoothing", smoothing=s)
    # The first sample has no predecessor: plain sigma.
    np.testing.assert_allclose(c.weights, sigma_step(small(), x0, ZETA, gamma, nu), atol=1e-15)
    w = c.weights
    p0, p1 = phi_of(c, x0), phi_of(c, x1)
    change = p1 @ w - p0 @ w
    want = sigma_step(c, x1, ZETA, gamma, nu) - gamma * s * np.outer(p1 - p0, change)
    c.delta_update(x1, ZETA, gamma, nu, robust="output_smoothing", smoothing=s)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-14)
    assert np.count_nonzero(p1 - p0) > 0


def test_normalised_rates_scale_the_whole_step():
    c = small()
    phi2 = float(np.sum(phi_of(c, X) ** 2))
    want = sigma_step(c, X, ZETA, 0.2 / (0.5 + phi2), 0.3)
    c.delta_update(X, ZETA, 0.2, 0.3, robust="normalized", epsilon=0.5)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    c = small()
    want = sigma_step(c, X, ZETA, 0.2 / (0.5 + np.linalg.norm(ZETA)), 0.3)
    c.delta_update(X, ZETA, 0.2, 0.3, robust="error_normalized", epsilon=0.5)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)


def test_learning_error_normalized_divides_by_the_learning_outputs_norm():
    # Three outputs, the first not learning: the rate is gamma / (epsilon + ||zeta_(1,2)||);
    # the old name divides by all three (its bits unchanged: the test above).
    zeta = np.array([2.0, 0.5, -1.25])
    learn = np.array([False, True, True])
    c = small(outputs=3)
    rate = 0.2 / (0.5 + np.linalg.norm(zeta[1:]))
    want = sigma_step(c, X, zeta, rate, 0.3)
    want[:, 0] = c.weights[:, 0]
    c.delta_update(X, zeta, 0.2, 0.3, learn, robust="learning_error_normalized", epsilon=0.5)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    old = small(outputs=3)
    old.delta_update(X, zeta, 0.2, 0.3, learn, robust="error_normalized", epsilon=0.5)
    assert not np.allclose(old.weights, c.weights, rtol=0, atol=1e-9)
    # Every output learning: the same law as error_normalized, to the bit.
    a, b = small(outputs=3), small(outputs=3)
    a.delta_update(X, zeta, 0.2, 0.3, robust="learning_error_normalized", epsilon=0.5)
    b.delta_update(X, zeta, 0.2, 0.3, robust="error_normalized", epsilon=0.5)
    assert a.weights.tobytes() == b.weights.tobytes()


def test_output_error_normalized_gives_each_output_its_own_rate():
    zeta = np.array([2.0, 0.5, -1.25])
    c = small(outputs=3)
    want = np.column_stack([sigma_step(c, X, zeta, 0.2 / (0.5 + abs(z)), 0.3)[:, j]
                            for j, z in enumerate(zeta)])
    c.delta_update(X, zeta, 0.2, 0.3, robust="output_error_normalized", epsilon=0.5)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    # With output smoothing, each output's push takes its own rate too.
    s, gamma, nu = 3.0, 0.2, 0.1
    x1 = X + np.array([0.04, -0.03, 0.02])
    c = small(outputs=3)
    learner = na.Learner("delta", c, robust=("output_smoothing", "output_error_normalized"),
                         smoothing=s, epsilon=0.5)
    learner.update(X, zeta, gamma, nu, 1.0)
    w = c.weights
    p0, p1 = phi_of(c, X), phi_of(c, x1)
    change = p1 @ w - p0 @ w
    rates = gamma / (0.5 + np.abs(zeta))
    on = p1 > 0
    want = w.copy()
    want[on] += rates * (np.outer(p1[on], zeta) - nu * w[on])
    want -= s * np.outer(p1 - p0, rates * change)
    learner.update(x1, zeta, gamma, nu, 1.0)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-14)
    assert np.count_nonzero(p1 - p0) > 0


@pytest.mark.parametrize("name", ["learning_error_normalized", "output_error_normalized"])
def test_the_new_rates_need_epsilon_and_refuse_the_other_rates(name: str) -> None:
    with pytest.raises(ValueError, match="epsilon"):
        small().delta_update(X, ZETA, 0.2, 0.3, robust=name)
    for other in ("normalized", "error_normalized"):
        with pytest.raises(ValueError, match="do not compose"):
            small().delta_update(X, ZETA, 0.2, 0.3, robust=(name, other), epsilon=0.5)
    with pytest.raises(ValueError, match="epsilon"):
        paper.variant(paper.experiment(4), "robust").replace(robust=name, epsilon=0.0)


def test_credit_shares_the_step_by_the_visits():
    c = small()
    gamma, nu = 0.2, 0.0
    learner = na.Learner("delta", c, robust="credit")
    visits = np.zeros(c.memory)
    x1 = X + np.array([0.05, 0.0, 0.0])
    for x in (X, X, x1):
        cells = c.active(x)
        shares = 1.0 / (visits[cells] + 1.0)
        scale = c.layers / shares.sum()
        gain = np.zeros(c.memory)
        gain[cells] = gamma * scale / (visits[cells] + 1.0)
        phi = phi_of(c, x)
        w = c.weights
        on = phi > 0
        want = w.copy()
        want[on] = w[on] + gain[on, None] * (np.outer(phi[on], ZETA) - nu * w[on])
        learner.update(x, ZETA, gamma, nu, 1.0)
        np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-14)
        visits[np.unique(cells)] += 1


def test_compositions_apply_each_part():
    # Output smoothing, then the projection of every weight the step moved.
    c = small()
    x1 = X + np.array([0.013, -0.008, 0.004])
    gamma, nu, s, bound = 0.2, 0.01, 3.0, 0.15
    kw = dict(robust=("output_smoothing", "projection"), smoothing=s, w_max=bound)
    want = sigma_step(c, X, ZETA, gamma, nu)
    moved = phi_of(c, X) > 0
    want[moved] = np.clip(want[moved], -bound, bound)
    c.delta_update(X, ZETA, gamma, nu, **kw)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    w = c.weights
    p0, p1 = phi_of(c, X), phi_of(c, x1)
    want = sigma_step(c, x1, ZETA, gamma, nu) - gamma * s * np.outer(p1 - p0, p1 @ w - p0 @ w)
    moved = (p1 > 0) | (p1 != p0)
    want[moved] = np.clip(want[moved], -bound, bound)
    c.delta_update(x1, ZETA, gamma, nu, **kw)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-14)
    assert np.abs(c.weights[moved]).max() <= bound
    learner = na.Learner("simpson", small(), robust=("projection", "output_smoothing"),
                         smoothing=1.0, w_max=0.3)
    assert learner.robust == ("projection", "output_smoothing")
    assert na.Learner("delta", small(), robust=["sigma", "projection"], w_max=1.0).robust \
        == "projection"
    with pytest.raises(ValueError, match="do not compose"):
        small().delta_update(X, ZETA, 0.2, 0.0, robust=("smoothing", "output_smoothing"),
                             smoothing=1.0)
    with pytest.raises(ValueError, match="do not compose"):
        na.ExperimentConfig(robust=("smoothing", "output_smoothing"), smoothing=1.0)
    with pytest.raises(ValueError, match="^w_max:"):
        na.ExperimentConfig(robust=("output_smoothing", "projection"), smoothing=1.0)
    # One spelling: a one-name tuple is the name; "+" joins names; order does not matter.
    cfg = na.ExperimentConfig(robust=("output_smoothing",), smoothing=1.0)
    assert cfg.robust == "output_smoothing" and cfg == na.ExperimentConfig(
        robust="output_smoothing", smoothing=1.0)
    two = na.ExperimentConfig(robust="projection+output_smoothing", smoothing=1.0, w_max=1.0)
    assert two.robust == ("projection", "output_smoothing") == two.robust_names
    assert two.core_config()["robust"] == "projection+output_smoothing"
    assert na.ExperimentConfig.from_dict(two.to_dict()) == two


# Experiment 4 in the robust variant of before composition (single-name output smoothing,
# kappa = 2e-3, nu = 0) on the calibrated plant, 3 trials: per-trial RMS (deg). Measured at
# bf5f26d; re-pin here after a change of the plant's last bits.
SINGLE_NAME_PINNED = [1.4061095701620143, 1.383645094304218, 1.298963932333814]


def test_a_single_name_keeps_its_bits():
    cfg = paper.experiment(4, plant="calibrated").replace(
        nu=0.0, learn=(False,) * 4 + (True,) * 2, robust="output_smoothing",
        smoothing=2e-3 * 50.0**2)
    res = na.run(cfg, trials=len(SINGLE_NAME_PINNED))
    assert res.rms_deg.tolist() == SINGLE_NAME_PINNED
    as_tuple = na.run(cfg.replace(robust=("output_smoothing", "sigma")), trials=3)
    assert as_tuple.rms_deg.tolist() == SINGLE_NAME_PINNED


def test_bad_values_name_the_field():
    c = small()
    for kwargs, field in ((dict(robust="projection"), "w_max"),
                          (dict(robust="deadzone"), "deadzone"),
                          (dict(robust="smoothing", smoothing=-1.0), "smoothing"),
                          (dict(robust="output_smoothing"), "smoothing"),
                          (dict(robust="leaky"), "robust"),
                          (dict(w_max=math.nan), "w_max")):
        with pytest.raises(ValueError, match=f"^{field}:"):
            c.delta_update(X, ZETA, 0.2, 0.3, **kwargs)
        with pytest.raises(ValueError, match=f"^{field}:"):
            na.ExperimentConfig(**kwargs)
    with pytest.raises(ValueError, match="^w_max:"):
        na.Learner("simpson", c, robust="projection", w_max=0.0)


def test_anti_windup_suspends_the_outputs_that_would_deepen_a_saturation():
    # zeta = [0.5, -1.25], both torques at +u_max: output 0's update lowers its torque (it
    # unwinds, s zeta > 0) and runs as sigma; output 1's would raise it (s zeta < 0): suspended.
    want = sigma_step(small(), X, ZETA, 0.2, 0.3)
    before = small().weights
    for update in ("delta", "rectangle"):
        c = small()
        if update == "delta":
            c.delta_update(X, ZETA, 0.2, 0.3, robust="anti_windup", saturation=[1.0, 1.0])
        else:
            learner = na.Learner("rectangle", c, robust="anti_windup")
            learner.update(X, ZETA, 0.2 / 0.02, 0.3, 0.02, saturation=np.array([1.0, 1.0]))
        np.testing.assert_allclose(c.weights[:, 0], want[:, 0], rtol=0, atol=1e-15)
        assert np.array_equal(c.weights[:, 1], before[:, 1])
    # Inside the limits (or no signs given) it is the plain law.
    for saturation in (None, [0.0, 0.0]):
        c = small()
        c.delta_update(X, ZETA, 0.2, 0.3, robust="anti_windup", saturation=saturation)
        np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    # Both would deepen theirs: nothing moves.
    c = small()
    c.delta_update(X, ZETA, 0.2, 0.3, robust="anti_windup", saturation=[-1.0, 1.0])
    assert np.array_equal(c.weights, before)
    # Signs without anti-windup are checked and unused.
    c = small()
    c.delta_update(X, ZETA, 0.2, 0.3, saturation=[1.0, -1.0])
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    for bad in ([1.0], [2.0, 0.0], [math.nan, 0.0], "up"):
        with pytest.raises(ValueError, match="^saturation:"):
            small().delta_update(X, ZETA, 0.2, 0.3, robust="anti_windup", saturation=bad)
        with pytest.raises(ValueError, match="^saturation:"):
            small().delta_update(X, ZETA, 0.2, 0.3, saturation=bad)
        with pytest.raises(ValueError, match="^saturation:"):
            na.Learner("delta", small(), robust="anti_windup").update(
                X, ZETA, 0.2, 0.3, 1.0, saturation=bad)


def test_anti_windup_in_the_controller_acts_only_while_a_torque_saturates():
    cfg = paper.variant(paper.experiment(4, plant="calibrated"), "robust")
    aw = cfg.replace(robust=(*cfg.robust_names, "anti_windup"))
    assert aw.robust == ("projection", "output_smoothing", "error_normalized", "anti_windup")
    # The calibrated plant's torque never reaches +-1 N m here: the preset's bits.
    rms = na.run(aw, trials=3).rms_deg.tolist()
    assert rms == PRESET_PINNED[0][:3]
    # A 0.2 N m limit saturates in the first trial: the suspended updates change the run.
    low = na.run(cfg.replace(u_max=0.2), trials=2)
    low_aw = na.run(aw.replace(u_max=0.2), trials=2)
    assert low.saturation[0] > 0.01
    assert not np.array_equal(low.max_weight, low_aw.max_weight)


def test_the_controller_applies_the_modification():
    base = paper.variant(paper.experiment(4), "learning")
    a = na.run(base.replace(robust="projection", w_max=1e-3), trials=3)
    assert a.max_weight.max() <= 1e-3
    b = na.run(base, trials=3)
    assert b.max_weight.max() > 1e-3
    c = na.run(base.replace(robust="sigma"), trials=3)
    assert np.array_equal(b.rms_deg, c.rms_deg)


# The default (sigma) results of the version before the robust modifications existed (commit
# a67d38d, built and run separately): per-trial RMS (deg) and max |w| of the learning variant,
# with viscous rotor friction only (the Coulomb term's tanh has since become a rational
# approximation within 3e-11, which moves the last bits of trials with Coulomb friction), re-pinned
# once for the in-house sin_cos of the plant and the trajectory (within 2 ulp of libm), which
# moves the last bits (the first differences at the 14th digit).
PINNED = {
    4: ([0.46444169979343936, 0.35610606587854976, 0.3550205421801264, 0.3531116632753013],
        [0.008631863583421542, 0.016696810451910085, 0.027893993679299508,
         0.03318265303679924]),
    1: ([0.46339459864057275, 0.35539386054945504, 0.36057492596381024],
        [0.036654071741245, 0.12570947946581257, 0.3025928819910458]),
}


@pytest.mark.parametrize("n", sorted(PINNED))
def test_sigma_results_are_those_of_before_bit_for_bit(n):
    rms, w = PINNED[n]
    cfg = paper.variant(paper.experiment(n, plant="calibrated", rotor_coulomb=0.0), "learning")
    res = na.run(cfg, trials=len(rms))
    assert res.rms_deg.tolist() == rms
    assert res.max_weight.tolist() == w


def test_drift_summary_on_a_curve_with_a_known_answer():
    n = 100
    rms = np.concatenate([np.linspace(2.0, 1.0, 50), np.full(50, 1.0)])
    rms[20] = 0.5  # the best
    rms[-10:] = 1.2
    w = np.linspace(1.0, 2.0, n)
    d = drift_summary(rms, w)
    assert d["best_rms_deg"] == 0.5 and d["best_trial"] == 21
    assert d["final_rms_deg"] == pytest.approx(1.2)
    assert d["final_over_best"] == pytest.approx(2.4)
    # middle tenth: trials 46-55 -> values of the ramp end and the flat 1.0
    mid = float(np.mean(rms[45:55]))
    assert d["trend"] == pytest.approx(1.2 / mid)
    assert d["weight_growth"] == pytest.approx(2.0 / w[49])
    assert drift_summary([], [])["best_rms_deg"] is None
    res = na.run(paper.experiment(4), trials=2)
    assert res.best_rms_deg == min(res.rms_deg) and res.best_trial in (1, 2)
    assert res.summary()["drift"]["best_trial"] == res.best_trial


def test_variants_by_name():
    assert paper.VARIANTS == ("as_stated", "learning", "robust")
    cfg = paper.experiment(2)
    assert paper.variant(cfg, "as_stated").replace(name="") == cfg.replace(name="")
    learning = paper.variant(cfg, "learning")
    assert learning.nu == pytest.approx(0.1 * cfg.norm**2)
    assert learning.learn == (False,) * 4 + (True,) * 2
    robust = paper.variant(cfg, "robust")
    h = 1.0 / cfg.frequency_hz
    assert set(robust.robust_names) == {"output_smoothing", "projection",
                                        *paper.ROBUST["modifications"]}
    assert robust.smoothing == pytest.approx(paper.ROBUST["kappa"] / h**2)
    assert robust.nu == paper.ROBUST["nu"] and robust.learn == learning.learn
    # The rate is a step per second: gamma_per_s h per update (0.2 at experiment 2's 100 Hz).
    assert robust.gamma == pytest.approx(paper.ROBUST["gamma_per_s"] * h) == 0.2
    assert robust.epsilon == paper.ROBUST["epsilon"]
    # The bound: the output, at most m c w_max, is bound_factor x the torque limit.
    c = cfg.norm / math.sqrt(cfg.layers)
    assert cfg.layers * c * robust.w_max == pytest.approx(paper.ROBUST["bound_factor"]
                                                         * cfg.u_max)
    assert "(robust)" in robust.name
    # At 50 Hz the step per update doubles; an integrated rule (eq. 12 integrates gamma over
    # h) takes gamma_per_s itself, at any rate: the same step per update as the delta rule.
    assert paper.variant(paper.experiment(4), "robust").gamma == pytest.approx(0.4)
    for n in (1, 3):
        assert paper.variant(paper.experiment(n), "robust").gamma == paper.ROBUST["gamma_per_s"]
    # An explicit gamma is a delta-rule step per update (gamma / h for an integrated rule).
    assert paper.variant(paper.experiment(4), "robust", gamma=0.2).gamma == 0.2
    assert paper.variant(paper.experiment(3), "robust", gamma=0.2).gamma == pytest.approx(10.0)
    with pytest.raises(ValueError, match="variant"):
        paper.variant(cfg, "fast")
    # The rigid arm's network has only u_k: every variant keeps its two outputs learning.
    rigid = paper.experiment(4, plant="rigid", learn=(True, True))
    for name in paper.VARIANTS:
        assert paper.variant(rigid, name).learn == (True, True)
    for name in paper.VARIANTS:
        assert all(ch.reason for ch in paper.variant_changes(cfg, name))


def test_sweep_points_and_curves():
    base = paper.variant(paper.experiment(4), "learning")
    points = [{"robust": "sigma"}, {"robust": "projection", "w_max": 0.002}]
    with ThreadPoolExecutor(2) as ex:
        t = na.sweep(base, points=points, trials=3, executor=ex, curves=True)
    rows = t.records()
    assert [r["robust"] for r in rows] == ["sigma", "projection"]
    assert rows[0]["w_max"] == 0.0 and rows[1]["w_max"] == 0.002
    assert len(rows[0]["rms_curve"]) == 3 and max(rows[1]["weight_curve"]) <= 0.002
    alone = na.run(base, trials=3)
    assert rows[0]["rms_curve"] == alone.rms_deg.tolist()
    assert rows[0]["best_rms_deg"] == alone.best_rms_deg
    with pytest.raises(ValueError, match="points"):
        na.sweep(base, grid={"nu": [0.1]}, points=points)


def test_longrun_writes_its_report(tmp_path):
    with ThreadPoolExecutor(2) as ex:
        data = longrun.longrun(tmp_path, trials=12, draws=2, mc_trials=4, experiments=(4,),
                               executor=ex)
    labels = [r["label"] for r in data["experiments"]["4"]]
    assert labels[:4] == [f"sigma nu={nu:g}" for nu in longrun.SIGMA_NU]
    assert {"e_mod", "deadzone", "projection", "smoothing", "robust"} <= set(labels)
    assert labels[-1].startswith("ideal sensors")
    for r in data["experiments"]["4"]:
        assert len(r["rms_deg"]) == 12 and r["verdict"]
    assert len(data["montecarlo"]) == 2
    # The Monte Carlo draws the plants; the variant keeps its own filter cutoff.
    assert "payload" in data["montecarlo"][0] and "filter_omega_f" not in data["montecarlo"][0]
    for name in ("longrun.md", "longrun.json", "longrun-rms.png", "longrun-weights.png",
                 "longrun-montecarlo.png"):
        assert (tmp_path / name).stat().st_size > 0
    md = (tmp_path / "longrun.md").read_text()
    assert "| robust |" in md and "Monte Carlo" in md and "boundedness" in md
    assert json.loads((tmp_path / "longrun.json").read_text())["trials"] == 12
    # A rerun resumes every row from the CSVs (no new runs) and gives the same numbers.
    with ThreadPoolExecutor(2) as ex:
        again = longrun.longrun(tmp_path, trials=12, draws=2, mc_trials=4, experiments=(4,),
                                executor=ex)
    assert again["experiments"] == data["experiments"]


def test_montecarlo_can_draw_the_filter_cutoff_too():
    with ThreadPoolExecutor(2) as ex:
        plants = longrun.montecarlo(2, 2, seed=3, executor=ex)
        both = longrun.montecarlo(2, 2, seed=3, executor=ex, distributions=UNCERTAIN)
    cutoffs = [r["filter_omega_f"] for r in both]
    assert all(2 * math.pi * 12.5 <= w <= 2 * math.pi * 25.0 for w in cutoffs)
    assert len(set(cutoffs)) == 2 and "filter_omega_f" not in plants[0]
    assert all(r["baseline_rms_deg"] > 0 and not r["baseline_diverged"] for r in plants + both)


def test_cli_run_prints_drift_and_longrun_writes(tmp_path, capsys):
    from neuroadaptive import cli

    assert cli.main(["run", "--experiment", "4", "--variant", "robust", "--trials", "3",
                     "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "experiment 4 (robust)" in text and "best rms" in text and "x best" in text
    assert cli.main(["longrun", "--out", str(tmp_path), "--trials", "10", "--draws", "0",
                     "--quiet"]) == 0
    assert "longrun.md" in capsys.readouterr().out
    data = json.loads((tmp_path / "longrun.json").read_text())
    assert set(data["experiments"]) == {"2", "4"} and data["montecarlo"] == []
    assert (tmp_path / "exp2.csv").exists() and (tmp_path / "exp4.csv").exists()


def test_draw_verdict_and_trials_to():
    assert longrun.trials_to([3.0, 2.0, 0.9, 0.5], 1.0) == 3
    assert longrun.trials_to([3.0, 2.0], 1.0) is None
    cfg = paper.variant(paper.experiment(4), "robust")
    rms = [4.0] + [0.9] * 199
    row = {"rms_curve": rms, "weight_curve": [0.1] * 200, **drift_summary(rms, [0.1] * 200),
           "diverged": False, "error": None}
    v = longrun.draw_verdict(cfg, row, 4.0)
    assert v["to_half"] == 2 and v["to_quarter"] == 2 and v["learns"] and v["lasts"]
    assert v["passes"] and v["in_bound"] and v["final_over_baseline"] == pytest.approx(0.225)
    out = longrun.draw_verdict(cfg, {**row, "weight_curve": [2 * cfg.w_max] * 200}, 4.0)
    assert out["in_bound"] is False and not out["lasts"] and not out["passes"]
    slow = longrun.draw_verdict(cfg, row, 3.0)
    assert slow["to_quarter"] is None and not slow["learns"] and slow["lasts"]


def test_tune_preset_scores_the_candidates(tmp_path):
    cands = {k: longrun.CANDIDATES[k] for k in list(longrun.CANDIDATES)[:2]}
    with ThreadPoolExecutor(2) as ex:
        res = longrun.tune_preset(1, 3, experiments=(4,), candidates=cands, executor=ex,
                                  out=tmp_path)
    assert [s["candidate"] for s in res["scores"]] == list(cands)
    assert res["choice"] in cands and len(res["rows"]) == 2
    assert all(r["baseline_rms_deg"] > 0 for r in res["rows"])
    assert res["seed"] == longrun.TUNING_SEED != 0
    assert res["test"] == "learns"
    assert all(isinstance(r["passes"], bool) and r["passes"] <= r["learns"] for r in res["rows"])
    with pytest.raises(ValueError, match="test: must be one of"):
        longrun.tune_preset(1, 3, candidates=cands, executor=ex, test="lasts")


def test_the_strict_selection_does_not_count_a_run_that_climbs_back():
    def row(label, learns, passes, last):
        return {"candidate": label, "learns": learns, "passes": passes,
                "last_over_baseline": last, "diverged": False}
    # "touches": reaches a quarter on both plants and climbs back on both; "keeps": learns on
    # one plant, and keeps it.
    rows = [row("touches", True, False, 0.30), row("touches", True, False, 0.30),
            row("keeps", True, True, 0.20), row("keeps", False, False, 0.80)]
    scores, choice = longrun.preset_choice(rows, ["touches", "keeps"], "learns")
    assert choice == "touches" and [s["learns"] for s in scores] == [2, 1]
    scores, choice = longrun.preset_choice(rows, ["touches", "keeps"], "strict")
    assert choice == "keeps" and [s["passes"] for s in scores] == [0, 1]
    # a divergence rules a candidate out while another has none
    rows.append({**row("keeps", True, True, 0.1), "diverged": True})
    assert longrun.preset_choice(rows, ["touches", "keeps"], "strict")[1] == "touches"


def test_the_cli_offers_the_tests_of_tune_preset():
    from neuroadaptive.cli import build_parser
    args = build_parser().parse_args(["longrun", "--out", "x", "--tune-preset"])
    assert (args.test, args.preset_trials) == ("learns", longrun.LEARNS["trials"])
    for test in longrun.TUNE_TESTS:
        assert build_parser().parse_args(["longrun", "--out", "x", "--test", test]).test == test
    with pytest.raises(SystemExit):
        build_parser().parse_args(["longrun", "--out", "x", "--test", "lasts"])


def test_the_kappa_round_chose_the_preset_and_the_first_rounds_rerun_as_they_ran():
    for n in (2, 4):
        exp = paper.experiment(n)
        # Each kappa candidate: the 25 Hz cutoff and smoothing kappa / h^2, the preset's rate.
        for mods, ch in longrun.KAPPA_CANDIDATES.values():
            cfg = longrun.candidate_config(n, mods, ch)
            assert cfg.filter_omega_f == 2.0 * math.pi * 25.0
            assert cfg.smoothing == pytest.approx(ch["kappa"] * exp.frequency_hz**2)
        # The candidate at kappa = 1e-2 is the preset itself with the step per update it had
        # then (gamma = 0.2), to the bit.
        # The rounds before the network's own filter ran without it (`before`).
        before = paper.variant(exp, "robust", network_filter_hz=None)
        then = paper.variant(exp, "robust", gamma=0.2, network_filter_hz=None)
        chosen = longrun.KAPPA_CANDIDATES[
            "error_normalized eps 0.1, gamma 0.2, filter 25 Hz, kappa 0.01"]
        assert paper.ROBUST["kappa"] == chosen[1]["kappa"]
        assert longrun.candidate_config(n, *chosen) == then
        # The rates rechecked at that cutoff and kappa: the first is that preset again.
        rates = list(longrun.PRESET_RATE_CANDIDATES.values())
        assert longrun.candidate_config(n, *rates[0]) == then
        assert {m for mods, _ in rates for m in mods} == {
            "error_normalized", "output_error_normalized", "learning_error_normalized"}
        # Its gamma rechecked there: the preset's 0.2 first, the rest differ from it in gamma
        # alone (an integrated rule takes gamma / h).
        gammas = {ch["gamma"]: (mods, ch) for mods, ch in longrun.PRESET_GAMMA_CANDIDATES.values()}
        assert longrun.candidate_config(n, *gammas[0.2]) == then
        for g, (mods, ch) in gammas.items():
            cfg = longrun.candidate_config(n, mods, ch)
            assert cfg == before.replace(gamma=g)
        # The step per second: today's preset, and the runs of that round at 0.2 per update
        # for experiment 2 (100 Hz) and 0.4 for experiment 4 (50 Hz).
        per_update, per_second = longrun.PRESET_STEP_CANDIDATES.values()
        assert longrun.candidate_config(n, *per_update) == then
        assert longrun.candidate_config(n, *per_second) == before
        assert longrun.candidate_config(n, *per_second) == longrun.candidate_config(
            n, *gammas[{2: 0.2, 4: 0.4}[n]])
        # epsilon, the bound, the loop's filter and the network's own rechecked under the step
        # per second: today's preset first, the rest differ from it in that field alone.
        for cands, field in ((longrun.PRESET_EPSILON_CANDIDATES, "epsilon"),
                             (longrun.PRESET_BOUND_CANDIDATES, "w_max"),
                             (longrun.PRESET_FILTER_CANDIDATES, "filter_omega_f"),
                             (longrun.NETWORK_FILTER_CANDIDATES, "network_filter_omega_f"),
                             (longrun.LINK_ERROR_CANDIDATES, "link_error")):
            cfgs = [longrun.candidate_config(n, *c) for c in cands.values()]
            assert cfgs[0] == before
            for cfg in cfgs[1:]:
                assert cfg == cfgs[0].replace(**{field: getattr(cfg, field)})
                assert getattr(cfg, field) != getattr(cfgs[0], field)
        # The mean-error round: the preset, its mean error, and the mean with the network's
        # own filter at the network-filters round's choice.
        point, mean, both = (longrun.candidate_config(n, *c)
                             for c in longrun.MEAN_ERROR_CANDIDATES.values())
        assert point == before and not point.mean_error
        assert mean == before.replace(mean_error=True)
        assert both == mean.replace(network_filter_omega_f=2 * math.pi * 18.75)
        # epsilon under the mean: the preset, then the mean round's run, then larger floors.
        cfgs = [longrun.candidate_config(n, *c) for c in longrun.MEAN_EPSILON_CANDIDATES.values()]
        assert cfgs[:2] == [point, mean]
        assert [c.epsilon for c in cfgs[1:]] == [0.1, 0.2, 0.4]
        assert all(c == mean.replace(epsilon=c.epsilon) for c in cfgs[2:])
        # The RMS norm: the preset, the mean alone (as in the mean-error round), the mean with
        # the RMS norm, zeta_k with it.
        cfgs = [longrun.candidate_config(n, *c) for c in longrun.MEAN_RMS_CANDIDATES.values()]
        assert cfgs == [point, mean, mean.replace(rms_norm=True), point.replace(rms_norm=True)]
        tie = [longrun.candidate_config(n, *c) for c in longrun.MEAN_RMS_TIE_CANDIDATES.values()]
        assert tie == cfgs[::2]
        # The network-filters round chose the network's own filter at 18.75 Hz (the Monte
        # Carlo did not confirm it: the preset keeps none), `network_filter_hz=18.75`.
        chosen = longrun.NETWORK_FILTER_CANDIDATES[
            "error_normalized eps 0.1, gamma 20 /s, filter 25 Hz, kappa 0.01, network filter "
            "18.75 Hz"]
        assert paper.ROBUST["network_filter_hz"] is None
        assert longrun.candidate_config(n, *chosen) == paper.variant(exp, "robust",
                                                                     network_filter_hz=18.75)
        bounds = [ch["bound_factor"] for _, ch in longrun.PRESET_BOUND_CANDIDATES.values()]
        assert [longrun.candidate_config(n, *c).w_max for c in
                longrun.PRESET_BOUND_CANDIDATES.values()] == pytest.approx(
            [paper.weight_bound(exp, b) for b in bounds])
        # The first rounds keep the variant they ran on: kappa 2e-3 at the default filter and
        # the step per update 0.2.
        first = longrun.candidate_config(
            n, *longrun.CANDIDATES["error_normalized eps 0.1, gamma 0.2"])
        assert first == paper.variant(exp, "robust", kappa=2e-3, filter_hz=None, gamma=0.2,
                                      network_filter_hz=None)
        assert first.filter_omega_f == exp.filter_omega_f
    from neuroadaptive.cli import build_parser
    for name in ("kappa", "preset-rates", "preset-gamma", "preset-step", "preset-epsilon",
                 "preset-bound", "preset-filters", "network-filters", "link-error"):
        args = build_parser().parse_args(["longrun", "--out", "x", "--candidates", name])
        assert args.candidates == name


def test_the_rate_candidates_are_valid_and_measured_on_plants_of_their_own():
    assert longrun.RATE_TUNING_SEED not in (0, longrun.TUNING_SEED)
    for label, (mods, ch) in longrun.RATE_CANDIDATES.items():
        for n in (2, 4):
            cfg = longrun.candidate_config(n, mods, ch)
            assert set(mods) <= set(cfg.robust_names) and cfg.epsilon == ch["epsilon"], label
    assert "error_normalized eps 0.1, gamma 0.2" in longrun.RATE_CANDIDATES  # the reference


# The robust preset (output smoothing, projection, error-normalised rate at 20 /s, the 25 Hz
# filter) on experiment 4 and the calibrated plant, 5 trials: per-trial RMS (deg) and max |w|.
# Re-pinned for the step per second (gamma 0.4 at 50 Hz; before: 0.2 per update, and before that
# 3cedd4a's 12.5 Hz and kappa 2e-3); re-pin here after a change of the plant's or the network's
# last bits. The long runs behind the preset are `neuroadaptive longrun` and benches/soak.py,
# not CI.
PRESET_PINNED = ([1.2338391253887595, 1.0536001744960621, 0.8672815451886727,
                  0.7270299162161917, 0.6277564661709583],
                 [0.05063381120577505, 0.07825715667072354, 0.10783687264586676,
                  0.1312928314610261, 0.15230321572041106])


def test_the_robust_preset_learns_fast_inside_its_bound():
    rms, w = PRESET_PINNED
    cfg = paper.variant(paper.experiment(4, plant="calibrated"), "robust")
    res = na.run(cfg, trials=len(rms))
    assert res.rms_deg.tolist() == rms and res.max_weight.tolist() == w
    assert res.max_weight.max() < cfg.w_max  # the projection has not acted
    assert np.all(np.diff(rms) < 0)  # it learns from every trial
    assert rms[-1] < 0.75 * rms[0]  # and loses a quarter of its first trial's error in 5


# Issue 18's hardest plant: rotor viscous friction (4.0, 1.5) N m s/rad, no Coulomb.
HEAVY_FRICTION = {"plant": "calibrated", "rotor_viscous": (4.0, 1.5),
                  "rotor_coulomb": (0.0, 0.0)}


def test_the_filter_cutoff_is_a_robust_parameter_of_the_preset():
    cfg = paper.experiment(4, plant="calibrated")
    robust = paper.variant(cfg, "robust")
    # The preset's cutoff is section 4.1's text, 25 Hz, for the fast loop and the network.
    assert paper.ROBUST["filter_hz"] == 25.0
    assert robust.filter_omega_f == 2.0 * math.pi * 25.0 != cfg.filter_omega_f
    assert paper.variant(cfg, "robust", filter_hz=25.0) == robust
    assert paper.variant_changes(cfg, "robust") == paper.robust_changes(cfg)
    assert [c.field for c in paper.robust_changes(cfg)][-1] == "filter_omega_f"
    # The network's own filter is an option of the preset, off by default.
    assert robust.network_filter_omega_f is None
    own_filter = paper.robust_changes(cfg, network_filter_hz=18.75)
    assert [c.field for c in own_filter][-1] == "network_filter_omega_f"
    assert own_filter[-1].value == 2.0 * math.pi * 18.75
    # None keeps cfg's own filter (the formula's 12.5 Hz) and changes nothing else.
    own = paper.variant(cfg, "robust", filter_hz=None)
    assert own.filter_omega_f == cfg.filter_omega_f
    assert own.replace(filter_omega_f=robust.filter_omega_f) == robust
    assert "filter_omega_f" not in [c.field for c in paper.robust_changes(cfg, filter_hz=None)]
    # Every robust keyword passes through variant().
    assert paper.variant(cfg, "robust", kappa=1e-3).smoothing == pytest.approx(
        1e-3 * cfg.frequency_hz**2)
    for bad in (0.0, -5.0, math.nan, math.inf, 1000.0, "25", True):
        with pytest.raises(ValueError, match="filter_hz"):
            paper.variant(cfg, "robust", filter_hz=bad)
    with pytest.raises(ValueError, match="filter_hz"):
        paper.variant(cfg, "learning", filter_hz=25.0)
    with pytest.raises(ValueError, match="kapa"):
        paper.variant(cfg, "robust", kapa=1e-3)


def test_the_network_can_have_a_velocity_filter_of_its_own():
    cfg = paper.variant(paper.experiment(4, plant="calibrated"), "robust")
    assert cfg.network_filter_omega_f is None  # as the paper: the network reads the loop's
    assert paper.experiment(4).network_filter_omega_f is None
    ref = na.run(cfg, 2).rms_deg
    # The loop's cutoff for the network's own filter: the same estimates, the same bits.
    same = na.run(cfg.replace(network_filter_omega_f=cfg.filter_omega_f), 2).rms_deg
    assert same.tobytes() == ref.tobytes()
    # A lower cutoff changes what the network learns from, not the loop without it.
    low = paper.variant(paper.experiment(4, plant="calibrated"), "robust",
                        network_filter_hz=12.5)
    assert low.network_filter_omega_f == 2.0 * math.pi * 12.5
    assert low.replace(network_filter_omega_f=None) == cfg
    assert na.run(low, 2).rms_deg.tobytes() != ref.tobytes()
    assert (na.run(low.replace(network=False), 1).rms_deg.tobytes()
            == na.run(cfg.replace(network=False), 1).rms_deg.tobytes())
    for bad in (0.0, -1.0, math.nan, math.inf, True, "12.5"):
        with pytest.raises(ValueError, match="network_filter_omega_f"):
            cfg.replace(network_filter_omega_f=bad)
        with pytest.raises(ValueError, match="network_filter_hz"):
            paper.variant(cfg, "robust", network_filter_hz=bad)


def test_the_torque_outputs_can_learn_from_the_link_error_too():
    cfg = paper.variant(paper.experiment(4, plant="calibrated"), "robust")
    assert cfg.link_error is None  # as the paper: u_k learns from z_3 alone (eq. 36)
    ref = na.run(cfg, 2)
    # c = 0 is z_3 alone, to the bit; c > 0 changes what u_k learns, not the loop without it.
    assert na.run(cfg.replace(link_error=0.0), 2).rms_deg.tobytes() == ref.rms_deg.tobytes()
    linked = paper.variant(paper.experiment(4, plant="calibrated"), "robust", link_error=0.3)
    assert linked.link_error == 0.3 and linked.replace(link_error=None) == cfg
    got = na.run(linked, 2)
    assert got.rms_deg[0] != ref.rms_deg[0]
    assert got.max_weight[0] != ref.max_weight[0]
    assert (na.run(linked.replace(network=False), 1).rms_deg.tobytes()
            == na.run(cfg.replace(network=False), 1).rms_deg.tobytes())
    change = paper.robust_changes(cfg, link_error=0.3)[-1]
    assert (change.field, change.value) == ("link_error", 0.3)
    assert "z_3 + 0.3 z_1" in change.reason
    for bad in (-1.0, math.nan, math.inf, True, "0.3"):
        with pytest.raises(ValueError, match="link_error"):
            cfg.replace(link_error=bad)
    with pytest.raises(ValueError, match="flexible"):
        paper.experiment(4).replace(plant="rigid", learn=(True, True), link_error=0.3)


def test_the_update_can_learn_from_the_periods_mean_error():
    cfg = paper.variant(paper.experiment(4, plant="calibrated"), "robust", mean_error=False)
    assert not cfg.mean_error  # as the paper: zeta_k at the sample (eq. 36)
    ref = na.run(cfg, 2)
    mean = paper.variant(paper.experiment(4, plant="calibrated"), "robust", mean_error=True)
    assert mean.mean_error and mean.replace(mean_error=False) == cfg
    got = na.run(mean, 2)
    assert got.rms_deg[0] != ref.rms_deg[0]
    assert got.max_weight[0] != ref.max_weight[0]
    # It changes what the network learns from, not the loop without it.
    assert (na.run(mean.replace(network=False), 1).rms_deg.tobytes()
            == na.run(cfg.replace(network=False), 1).rms_deg.tobytes())
    change = paper.robust_changes(cfg, mean_error=True)[-1]
    assert (change.field, change.value) == ("mean_error", True)
    assert "20 ms period" in change.reason and "10 ms of delay" in change.reason
    assert all(c.field != "mean_error" for c in paper.robust_changes(cfg, mean_error=False))
    for bad in (1, 0, None, "yes"):
        with pytest.raises(ValueError, match="mean_error"):
            cfg.replace(mean_error=bad)
    # The rigid arm has one error, z, and learns from its mean as well.
    rigid = paper.experiment(4).replace(plant="rigid", learn=(True, True), frequency_hz=100.0)
    assert (na.run(rigid.replace(mean_error=True), 1).rms_deg[0]
            != na.run(rigid, 1).rms_deg[0])


def test_the_learner_can_take_the_errors_size_from_the_caller():
    # magnitude: each output's error size for the rates, while the step is along zeta.
    size = np.array([0.9, 0.2])
    c = small()
    want = sigma_step(c, X, ZETA, 0.2 / (0.5 + np.linalg.norm(size)), 0.3)
    na.Learner("delta", c, robust="error_normalized", epsilon=0.5).update(
        X, ZETA, 0.2, 0.3, 1.0, magnitude=size)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    c = small(outputs=2)
    want = np.column_stack([sigma_step(c, X, ZETA, 0.2 / (0.5 + m), 0.3)[:, j]
                            for j, m in enumerate(size)])
    na.Learner("delta", c, robust="output_error_normalized", epsilon=0.5).update(
        X, ZETA, 0.2, 0.3, 1.0, magnitude=size)
    np.testing.assert_allclose(c.weights, want, rtol=0, atol=1e-15)
    # |zeta_j| given is no size given, to the bit.
    a, b = small(), small()
    na.Learner("delta", a, robust="error_normalized", epsilon=0.5).update(X, ZETA, 0.2, 0.3, 1.0)
    na.Learner("delta", b, robust="error_normalized", epsilon=0.5).update(
        X, ZETA, 0.2, 0.3, 1.0, magnitude=np.abs(ZETA))
    assert a.weights.tobytes() == b.weights.tobytes()
    for bad in ([0.1], [0.1, -0.2], [np.nan, 0.1]):
        with pytest.raises(ValueError, match="magnitude"):
            na.Learner("delta", small(), robust="error_normalized", epsilon=0.5).update(
                X, ZETA, 0.2, 0.3, 1.0, magnitude=bad)


def test_the_rate_can_be_normalised_by_the_periods_rms_error():
    exp = paper.experiment(4, plant="calibrated")
    mean = paper.variant(exp, "robust", mean_error=True)
    assert not mean.rms_norm  # the size of the error it learns from
    rms = paper.variant(exp, "robust", mean_error=True, rms_norm=True)
    assert rms.replace(rms_norm=False) == mean
    ref, got = na.run(mean, 2), na.run(rms, 2)
    assert got.rms_deg[1] != ref.rms_deg[1] and got.max_weight[1] != ref.max_weight[1]
    # It changes only the rates that measure the error: a fixed rate learns the same bits.
    fixed = paper.variant(exp, "robust", mean_error=True, modifications=())
    assert (na.run(fixed.replace(rms_norm=True), 2).rms_deg.tobytes()
            == na.run(fixed, 2).rms_deg.tobytes())
    # Along zeta_k too (no mean): another run than zeta_k's own size.
    point = paper.variant(exp, "robust")
    assert na.run(point.replace(rms_norm=True), 2).rms_deg[1] != na.run(point, 2).rms_deg[1]
    change = paper.robust_changes(exp, rms_norm=True)[-1]
    assert (change.field, change.value) == ("rms_norm", True)
    assert "20 ms period" in change.reason
    assert all(c.field != "rms_norm" for c in paper.robust_changes(exp))
    for bad in (1, None, "yes"):
        with pytest.raises(ValueError, match="rms_norm"):
            exp.replace(rms_norm=bad)


def test_the_filter_lag_destabilises_the_fast_loop_under_heavy_rotor_friction():
    # Backstepping alone (no network) on the (4.0, 1.5) plant: with section 4.1's 12.5 Hz
    # filter a 2.6 Hz oscillation of joint 2 grows until the torque saturates; with exact
    # velocities, or the text's 25 Hz, it does not (docs/paper.md#r4-the-long-run).
    base = paper.experiment(4, **HEAVY_FRICTION).replace(network=False)
    slow = na.run(base, trials=6)
    assert slow.saturation[0] == 0.0 and slow.saturation[-1] > 0.2
    assert slow.rms_joint_deg[-1, 1] > 2.0 * slow.rms_joint_deg[0, 1]
    for cfg in (base.replace(ideal_velocities=True, encoders=False),
                paper.variant(base, "robust", filter_hz=25.0)):
        res = na.run(cfg, trials=6)
        assert res.saturation.max() == 0.0
        assert res.rms_joint_deg[-1, 1] < 1.2 * res.rms_joint_deg[0, 1]


def test_with_a_stable_fast_loop_the_preset_learns_the_heavy_friction():
    # At the 12.5 Hz filter the preset on the (4.0, 1.5) plant stays near its baseline; with
    # its 25 Hz filter it reaches a quarter of its own baseline within 30 trials (trial 12 when
    # measured), its torque never saturating.
    cfg = paper.variant(paper.experiment(4, **HEAVY_FRICTION), "robust", filter_hz=25.0)
    baseline = na.run(cfg.replace(network=False), trials=3).rms_deg[-1]
    res = na.run(cfg, trials=30)
    assert res.rms_deg.min() <= 0.25 * baseline
    assert res.saturation.max() == 0.0
    assert res.max_weight.max() <= cfg.w_max


def test_the_filter_candidates_are_judged_on_plants_alone_against_their_own_baseline(tmp_path):
    assert longrun.FILTER_TUNING_SEED not in (0, longrun.TUNING_SEED, longrun.RATE_TUNING_SEED)
    assert "filter_omega_f" not in longrun.PLANT_UNCERTAIN
    assert set(longrun.PLANT_UNCERTAIN) | {"filter_omega_f"} == set(UNCERTAIN)
    omegas = [longrun.candidate_config(4, m, ch).filter_omega_f
              for m, ch in longrun.FILTER_CANDIDATES.values()]
    assert omegas[0] == paper.experiment(4).filter_omega_f  # the default is a candidate
    assert omegas[-1] == pytest.approx(50.0 * math.pi)  # the text's 25 Hz
    cands = {k: longrun.FILTER_CANDIDATES[k] for k in list(longrun.FILTER_CANDIDATES)[::2]}
    with ThreadPoolExecutor(2) as ex:
        res = longrun.tune_preset(1, 3, experiments=(4,), candidates=cands, executor=ex,
                                  seed=longrun.FILTER_TUNING_SEED,
                                  distributions=longrun.PLANT_UNCERTAIN, out=tmp_path)
    rows = {r["candidate"]: r for r in res["rows"]}
    slow, fast = (rows[k] for k in cands)
    # The same drawn plant, each candidate's baseline run with its own filter cutoff.
    assert slow["sample"] == fast["sample"]
    assert slow["baseline_rms_deg"] != fast["baseline_rms_deg"]
    # The default cutoff's candidate has the experiment's own loop: the common baseline.
    assert (tmp_path / "preset-exp4-baseline.csv").exists()
    assert not (tmp_path / "preset-exp4-baseline-0.csv").exists()
    assert (tmp_path / "preset-exp4-baseline-1.csv").exists()
