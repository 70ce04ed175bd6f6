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
                                       "output_smoothing")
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
    4: ([0.46444169979345923, 0.3561060658785277, 0.3550205421801244, 0.3531116632753015],
        [0.008631863583421542, 0.016696810451910085, 0.027893993679299508,
         0.03318265303679924]),
    1: ([0.4633945986405343, 0.35539386054941774, 0.36057492596381496],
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
    assert robust.robust == "output_smoothing"
    assert robust.smoothing == pytest.approx(paper.ROBUST["kappa"] / h**2)
    assert robust.nu == paper.ROBUST["nu"] and robust.learn == learning.learn
    assert "(robust)" in robust.name
    # An integrated rule keeps the learning variant's gamma / h.
    r1 = paper.variant(paper.experiment(1), "robust")
    assert r1.gamma == pytest.approx(paper.experiment(1).gamma * paper.experiment(1).frequency_hz)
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
