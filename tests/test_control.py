"""The multirate controller and the closed-loop runner."""

from __future__ import annotations

import dataclasses
import math

import neuroadaptive as na
import numpy as np
import pytest

# A short trial (0.25 s = 500 fast steps) keeps these checks quick; the laws are the same.
SHORT = dict(period_s=0.25, amplitude_deg=(2.0, 1.0))


def desired(t: float, amp_rad: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    w = 2 * math.pi / period
    return amp_rad * math.sin(w * t), amp_rad * w * math.cos(w * t)


def backstepping_reference(x: np.ndarray, t: float, cfg: na.ExperimentConfig,
                           uk: np.ndarray | float = 0.0) -> np.ndarray:
    """Eqs. (2), (56)-(58) with mu_1k = mu_2k = 0 and the held torque term `uk`, written here
    from the paper, then saturation."""
    amp = np.radians(cfg.amplitude_deg)
    th, thd, ph, phd = x[0:2], x[2:4], x[4:6], x[6:8]
    d, dd = desired(t, amp, cfg.period_s)
    lam, g1, g2, g3 = (np.array(g) for g in (cfg.lambda_, cfg.g1, cfg.g2, cfg.g3))
    z1 = lam * (th - d) + (thd - dd)  # eq. (2)
    mu1 = th - g1 * z1  # eq. (56)
    z2 = ph - mu1
    mu2 = thd - z1 - g2 * z2  # eq. (57)
    z3 = phd - mu2
    u = uk - z2 - g3 * z3  # eq. (58)
    return np.clip(u, -cfg.u_max, cfg.u_max)


class Drive:
    """The drive of docs/paper.md#d19-the-drive-and-the-other-plant-elements, written out: the
    commanded torque acts `loop_delay` fast steps later, times the torque gain (no amplifier
    lag in these plants)."""

    def __init__(self, cfg: na.ExperimentConfig) -> None:
        assert cfg.amplifier_hz == 0
        self.line = [np.zeros(2)] * cfg.loop_delay
        self.gain = np.asarray(cfg.torque_gain)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        self.line.append(u)
        return self.gain * self.line.pop(0)


@pytest.mark.parametrize("plant", sorted(na.paper.PLANTS))
def test_network_off_equals_independent_backstepping(plant: str) -> None:
    cfg = na.paper.baseline("backstepping", plant=plant).replace(ideal_velocities=True, **SHORT)
    res = na.run(cfg, trials=1, traces=True, trace_every=1)
    arm = cfg.build_arm()
    drive = Drive(cfg)
    dt = 1.0 / cfg.fast_hz
    x = np.zeros(8)  # the trajectory starts at theta_d(0) = 0; the arm starts there at rest
    us, thetas = [], []
    for i in range(cfg.trial_steps):
        u = backstepping_reference(x, i * dt, cfg)
        us.append(u)
        thetas.append(x[0:2].copy())
        x = arm.simulate(x, drive(u)[None, :], dt)[-1]
    us = np.array(us)
    assert res.traces is not None
    assert np.max(np.abs(res.traces["u"] - us)) < 1e-12
    assert np.max(np.abs(res.traces["theta"] - np.array(thetas))) < 1e-12
    assert np.max(np.abs(us)) > 1e-3  # the law did something


def test_network_output_held_between_samples() -> None:
    cfg = na.paper.experiment(4).replace(layers=50, **SHORT)
    res = na.run(cfg, trials=2, traces=True, trace_every=1)
    assert res.traces is not None
    y = res.traces["network"]
    change = np.flatnonzero(np.any(np.diff(y, axis=0) != 0.0, axis=1)) + 1
    n = cfg.period_steps
    assert n == 40
    assert change.size > 10
    assert np.all(change % n == 0), change[change % n != 0][:5]


@pytest.mark.parametrize("plant", sorted(na.paper.PLANTS))
def test_step_from_python_reproduces_run_bit_for_bit(plant: str) -> None:
    cfg = na.paper.experiment(2, plant=plant).replace(layers=60, **SHORT)
    res = na.run(cfg, trials=2, traces=True, trace_every=1)
    ctrl = na.MultirateController(cfg.core_config())
    arm = cfg.build_arm()
    drive = Drive(cfg)
    links = [na.Encoder.paper_link(), na.Encoder.paper_link()]
    rotors = [na.Encoder.paper_rotor(0), na.Encoder.paper_rotor(1)]
    dt = 1.0 / cfg.fast_hz
    x = np.zeros(8)
    thetas, torques = [], []
    for i in range(2 * cfg.trial_steps):
        meas = np.array([links[0].quantize(x[0]), links[1].quantize(x[1]),
                         rotors[0].quantize(x[4]), rotors[1].quantize(x[5])])
        u = ctrl.step(i * dt, meas)
        thetas.append(x[0:2].copy())
        torques.append(u)
        x = arm.simulate(x, drive(u)[None, :], dt)[-1]
    assert res.traces is not None
    assert np.array_equal(np.array(torques), res.traces["u"])
    assert np.array_equal(np.array(thetas), res.traces["theta"])
    assert np.array_equal(ctrl.weights, res_weights(cfg, trials=2))


def res_weights(cfg: na.ExperimentConfig, trials: int) -> np.ndarray:
    """The weights after `trials` trials of `run`'s loop."""
    sim = na.Simulation(cfg.build_arm(), cfg.core_config())
    for _ in range(trials):
        assert sim.run_trial() is not None
    return sim.weights


def test_divergence_is_caught_and_reported() -> None:
    # An RMS bound below what the first trial can reach: the run must stop, say why, and
    # return only finite numbers.
    cfg = na.paper.baseline("backstepping").replace(rms_max_deg=1e-6, **SHORT)
    res = na.run(cfg, trials=5)
    assert res.diverged
    assert res.diverged_at is not None and res.diverged_at[1] == 0
    assert "RMS" in res.divergence_reason
    assert res.trials == 0
    # A deliberately unstable loop: positive feedback through huge link gains drives |theta|
    # past its bound within the first trial.
    bad = na.paper.baseline("backstepping").replace(g1=(200.0, 200.0), g3=(50.0, 50.0),
                                                    u_max=50.0, theta_max_deg=90.0)
    res = na.run(bad, trials=3)
    assert res.diverged, "expected the high-gain loop to diverge"
    assert all(np.isfinite(res.rms_deg))


def test_runs_are_deterministic_across_threads() -> None:
    a = na.paper.experiment(4).replace(layers=40, **SHORT)
    b = a.replace(update="trapezoid", seed=3)
    one = [na.run(c, trials=3) for c in (a, b)]
    serial = na.run_many([a, b], trials=3, threads=1)
    parallel = na.run_many([a, b], trials=3, threads=2)
    for r1, r2, r3 in zip(one, serial, parallel, strict=True):
        assert np.array_equal(r1.rms_deg, r2.rms_deg)
        assert np.array_equal(r1.rms_deg, r3.rms_deg)
        assert np.array_equal(r1.max_weight, r3.max_weight)


def test_head_is_the_shorter_run_bit_for_bit() -> None:
    # Result.head(n) of a long run stands in for run(cfg, n) (the report shares its long runs
    # with Table 5 this way): every metric, fault counter and trace the same bits.
    cfg = na.paper.variant(na.paper.experiment(4), "robust").replace(layers=40, **SHORT)
    long = na.run(cfg, trials=5, traces=[0, 2, 4], trace_every=7)
    short = na.run(cfg, trials=3, traces=[0, 2, 4], trace_every=7)
    head = long.head(3)
    assert head.trials == head.trials_requested == 3 and not head.diverged
    for k in na.experiment.METRICS:
        assert np.array_equal(getattr(head, k), getattr(short, k)), k
    assert head.faults.keys() == short.faults.keys()
    assert all(np.array_equal(head.faults[k], short.faults[k]) for k in short.faults)
    assert head.traces is not None and short.traces is not None
    assert head.traces.keys() == short.traces.keys()
    assert all(np.array_equal(head.traces[k], short.traces[k]) for k in short.traces)
    assert set(np.unique(head.traces["trial"])) == {0, 2}
    assert head.summary() == short.summary()
    # A divergence is the head's only if it came within its trials.
    late = dataclasses.replace(long, diverged=True, diverged_at=(9.0, 4), divergence_reason="x")
    assert not late.head(4).diverged and late.head(4).diverged_at is None
    assert late.head(5).diverged and late.head(5).diverged_at == (9.0, 4)
    with pytest.raises(ValueError, match="asked for 5 trials"):
        long.head(6)
    with pytest.raises(ValueError, match="trials"):
        long.head(0)


def test_result_round_trip(tmp_path) -> None:
    cfg = na.paper.experiment(3).replace(layers=30, **SHORT)
    res = na.run(cfg, trials=2, traces=[1])
    path = tmp_path / "r.json"
    res.save(path)
    back = na.Result.load(path)
    assert back.config == cfg
    assert np.array_equal(back.rms_deg, res.rms_deg)
    assert back.traces is not None and res.traces is not None
    assert np.array_equal(back.traces["theta"], res.traces["theta"])
    assert set(np.unique(back.traces["trial"])) == {1}


def test_paper_presets() -> None:
    for n, (f, upd, m) in {1: (100, "simpson", 150), 2: (100, "delta", 200),
                          3: (50, "simpson", 300), 4: (50, "delta", 400)}.items():
        cfg = na.paper.experiment(n)
        assert (cfg.frequency_hz, cfg.update, cfg.layers) == (f, upd, m)
        assert (cfg.gamma, cfg.nu, cfg.norm, cfg.payload) == (0.2, 2.0, 0.1, 0.54)
    assert na.paper.baseline("pid_tuned").controller == "pid"
    assert na.paper.baseline("backstepping").network is False


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: na.ExperimentConfig(frequency_hz=300.0), "frequency_hz"),
        (lambda: na.ExperimentConfig(update="euler"), "update"),
        (lambda: na.ExperimentConfig(learn=(True,) * 5), "learn"),
        (lambda: na.ExperimentConfig(gamma=-1.0), "gamma"),
        (lambda: na.ExperimentConfig(layers=0), "layers"),
        (lambda: na.ExperimentConfig().replace(bogus=1), "bogus"),
        (lambda: na.paper.experiment(7), "experiment"),
        (lambda: na.paper.baseline("lqr"), "baseline"),
        (lambda: na.run(na.ExperimentConfig(), trials=0), "trials"),
    ],
)
def test_bad_input_names_the_argument(call, needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        call()


def test_controller_rejects_bad_measurements() -> None:
    ctrl = na.MultirateController(na.paper.experiment(4).replace(layers=20).core_config())
    with pytest.raises(ValueError, match="measurement"):
        ctrl.step(0.0, np.zeros(3))
    with pytest.raises(ValueError, match="theta"):
        ctrl.step(0.0, np.array([np.nan, 0.0, 0.0, 0.0]))
    u = ctrl.step(0.0, np.zeros(4))
    assert u.shape == (2,) and ctrl.sampled and ctrl.steps == 1


def test_rigid_arm_closed_loop_learns_with_eq4() -> None:
    # Eq. (4) on the rigid arm, u = u_k - G z, with the CMAC's two outputs learning u_k (the
    # calibrated plant's friction: the rigid arm has no stick-slip).
    cfg = na.ExperimentConfig(plant="rigid", learn=(True, True), nu=1e-3,
                              **na.paper.PLANTS["calibrated"])
    res = na.run(cfg, trials=10)
    assert not res.diverged
    assert res.rms_deg[-1] < 0.7 * res.rms_deg[0]
    with pytest.raises(ValueError, match="learn"):
        na.ExperimentConfig(plant="rigid")  # six learning flags for a two-output network
