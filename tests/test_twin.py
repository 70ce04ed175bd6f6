"""The plant elements of the twin (docs/paper.md#d19-the-drive-and-the-other-plant-elements)
and the identification against the robot's measurements (docs/paper.md#d20-the-identification).

References are independent of the library's loops: the drive and the Ziegler-Nichols loop
re-run step by step in Python on `FlexibleJointArm.simulate`, eqs. (51)-(52) with spring
damping written out here, and the locked-rotor link solved by scipy.
"""

import json
import math
from concurrent.futures import ThreadPoolExecutor

import neuroadaptive as na
import numpy as np
import pytest
from neuroadaptive import identification as idn
from neuroadaptive.experiment import BARE_PLANT, PLANT_FIELDS
from scipy.integrate import solve_ivp

DT = 5e-4


def test_spring_damping_enters_both_equations_of_motion():
    arm = na.FlexibleJointArm.paper(0.0, spring_damping=(0.03, 0.05))
    plain = na.FlexibleJointArm.paper(0.0)
    x = np.array([0.2, -0.1, 0.5, -0.3, 0.25, -0.05, 0.1, 0.4])
    u = np.array([0.1, -0.2])
    d, d0 = arm.derivative(x, u), plain.derivative(x, u)
    tau = np.array([0.03, 0.05]) * (x[6:8] - x[2:4])  # C_s (phi' - theta')
    m = arm.mass_matrix(x[1])
    np.testing.assert_allclose(m @ (d[2:4] - d0[2:4]), tau, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.array([0.0111, 0.0085]) * (d[6:8] - d0[6:8]), -tau,
                               rtol=1e-12, atol=1e-15)


def python_p_loop(arm, joint, kp, deflection, steps, delay=0, gain=(1.0, 1.0), hold=1000.0):
    """The Ziegler-Nichols loop, one RK4 step at a time through `simulate`: the torque
    computed from the state at step k acts over step k + delay, times its gain."""
    x = np.zeros(8)
    x[joint] = deflection
    line = [np.zeros(2)] * delay
    out = [x[joint]]
    for _ in range(steps):
        u = np.zeros(2)
        u[joint] = -kp * x[joint]
        u[1 - joint] = -hold * x[5 - joint]
        u = np.clip(u, -1.0, 1.0)
        if delay:
            line.append(u)
            u = line.pop(0)
        x = arm.simulate(x, (u * np.asarray(gain))[None, :], DT)[1]
        out.append(x[joint])
    return np.array(out)


@pytest.mark.parametrize("delay, gain", [(0, (1.0, 1.0)), (3, (1.0, 1.0)), (1, (0.7, 1.2))])
def test_p_loop_is_the_loop_through_the_drive(delay, gain):
    arm = na.FlexibleJointArm.paper(0.54, rotor_viscous=(0.3, 0.2))
    ours = arm.p_loop(0, 2.0, deflection=0.2, duration=0.5, loop_delay=delay,
                      torque_gain=gain)
    ref = python_p_loop(arm, 0, 2.0, 0.2, 1000, delay, gain)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-12)


def test_a_stuck_rotor_leaves_the_link_on_its_locked_spring():
    # Link 1 released 0.06 rad from its rotor, no control: the spring pulls the rotor with
    # K A0 = 0.24 N m, below the static level 0.3 N m, so the rotor never moves and link 1
    # oscillates as the locked-rotor link system would (rotor 2 held too).
    arm = na.FlexibleJointArm.paper(0.0, rotor_coulomb=(0.1, 0.1), rotor_static=(0.3, 0.3),
                                    coulomb_width=0.015)
    th = arm.p_loop(0, 0.0, deflection=0.06, duration=3.0, hold_stiffness=1000.0)
    k = np.diag([4.0, 4.0])

    def links(t, y):
        m = arm.mass_matrix(y[1])
        h = arm.mass_matrix(0.0)[0, 1] - arm.mass_matrix(math.pi / 2)[0, 1]  # beta
        c = h * math.sin(y[1]) * np.array([-(2 * y[2] * y[3] + y[3] ** 2), y[2] ** 2])
        acc = np.linalg.solve(m, -k @ y[:2] - c)
        return np.concatenate([y[2:], acc])

    t = np.arange(th.size) * DT
    ref = solve_ivp(links, (0, t[-1]), [0.06, 0, 0, 0], t_eval=t, method="DOP853",
                    rtol=1e-10, atol=1e-12).y[0]
    np.testing.assert_allclose(th, ref, atol=2e-5)
    # Above the static level the rotor breaks away and the oscillation loses energy.
    big = arm.p_loop(0, 0.0, deflection=0.2, duration=3.0)[-3000:]
    assert 0.5 * (big.max() - big.min()) < 0.8 * 0.2


def test_the_drive_in_the_closed_loop_and_its_checkpoint(tmp_path):
    # The identified plant (stick-slip, a one-sample delay, torque gains) with an amplifier
    # lag too: the run is finite and differs from the ideal drive's; a run stopped and resumed
    # from its checkpoint (the delay line, the amplifier, the stuck rotors saved) is the
    # uninterrupted run to the bit.
    cfg = na.paper.experiment(4, amplifier_hz=200.0, layers=60)
    whole = na.run(cfg, trials=3)
    assert np.all(np.isfinite(whole.rms_deg))
    ideal = na.run(cfg.replace(loop_delay=0, amplifier_hz=0.0, torque_gain=(1.0, 1.0)),
                   trials=3)
    assert whole.rms_deg.tolist() != ideal.rms_deg.tolist()
    p = tmp_path / "run.nasim"
    na.run(cfg, trials=2, checkpoint=p, checkpoint_every=1)
    resumed = na.run(cfg, trials=3, checkpoint=p, checkpoint_every=1)
    assert resumed.rms_deg.tolist() == whole.rms_deg.tolist()
    assert resumed.max_weight.tolist() == whole.max_weight.tolist()


def test_monte_carlo_draws_are_valid_plants_on_every_named_plant():
    import sys

    sweep = sys.modules["neuroadaptive.sweep"]
    for name in na.paper.PLANTS:
        base = na.paper.experiment(4, plant=name)
        for s in range(30):
            drawn = sweep.draw(sweep.UNCERTAIN, base, 3, s)
            cfg = sweep.apply_draw(base, drawn)  # validated: a static level >= Coulomb
            for fs, fc in zip(cfg.rotor_static, cfg.rotor_coulomb, strict=True):
                assert fs == 0 or fs >= fc
            assert cfg.rotor_coulomb == tuple(drawn["rotor_coulomb"])


def test_new_plant_fields_are_validated_and_old_files_keep_their_meaning():
    for bad, name in ((dict(loop_delay=17), "loop_delay"), (dict(loop_delay=-1), "loop_delay"),
                      (dict(torque_gain=(1.0, 0.0)), "torque_gain"),
                      (dict(rotor_static=(0.01, 0.0), rotor_coulomb=(0.05, 0.0)),
                       "rotor_static"),
                      (dict(spring_damping=(-0.1, 0.0)), "spring_damping"),
                      (dict(amplifier_hz=-1.0), "amplifier_hz")):
        with pytest.raises(ValueError, match=name):
            na.ExperimentConfig(**bad)
    cfg = na.ExperimentConfig()
    old = {k: v for k, v in cfg.to_dict().items()
           if k not in ("rotor_static", "stribeck_velocity", "spring_damping", "loop_delay",
                        "amplifier_hz", "torque_gain")}
    back = na.ExperimentConfig.from_dict(old)
    assert (back.loop_delay, back.torque_gain, back.rotor_static) == (0, (1.0, 1.0), (0.0, 0.0))
    for name, plant in na.paper.PLANTS.items():
        assert set(plant) == set(PLANT_FIELDS), name
        c = na.paper.experiment(4, plant=name)
        assert all(getattr(c, k) == v for k, v in plant.items())
        assert na.ExperimentConfig.from_dict(c.to_dict()) == c
    with pytest.raises(ValueError, match="plant"):
        na.paper.baseline("backstepping", plant="no such plant")


def test_the_identification_table_has_every_measurement():
    rows = idn.evaluate(dict(na.paper.PLANTS["calibrated"]))
    assert [r["name"] for r in rows] == [m.name for m in idn.MEASUREMENTS]
    assert len(rows) == 15
    by = {r["name"]: r for r in rows}
    # Section 4.1's frequencies (the payload inertia is solved from the last one).
    for name in ("f1 without payload (Hz)", "f2 without payload (Hz)", "f1 with payload (Hz)",
                 "f2 with payload (Hz)"):
        assert by[name]["within"], by[name]
    assert by["f2 with payload (Hz)"]["residual"] == pytest.approx(0.0, abs=1e-9)
    # The calibrated plant's first Fig. 3 value, against the paper's 5.0 deg.
    bs = by["backstepping RMS (deg)"]
    assert bs["model"] == pytest.approx(1.4651485305664897, rel=1e-12)
    assert bs["residual"] == pytest.approx(bs["model"] / 5.0 - 1.0)
    assert by["PID tuned without payload"]["model"] == "diverges"
    assert by["PID tuned without payload"]["residual"] is None
    json.dumps(idn._plain(rows))
    assert idn.objective(rows, prior=None) > 0


def test_the_default_reading_finds_k_u_near_k_on_a_viscous_plant():
    # Viscous friction only, no stiction: the linear limit K_u = K = 4 N m/rad; the observer's
    # reading (amplitude 0.8 after 5 periods) sustains a little below it, never above.
    plant = {**BARE_PLANT, "rotor_viscous": (0.5, 0.5)}
    for joint in (0, 1):
        z = idn.ziegler_nichols(plant, joint, 0.0)
        assert 3.0 < z["ku"] <= 4.0 * 1.02, z
        assert z["pu"] == pytest.approx((1.497, 0.269)[joint], rel=0.05)
    with pytest.raises(ValueError, match="sustain"):
        idn.ZNReading(sustain=1.5)


def test_identify_searches_a_structure_and_keeps_every_evaluation(tmp_path):
    r = idn.identify("shared friction", samples=2, starts=1, evaluations=3, seed=1)
    assert r.evaluations == len(r.history) >= 3
    assert r.objective == min(h["objective"] for h in r.history)
    assert set(r.plant) >= {"rotor_viscous", "rotor_coulomb"}
    assert r.within == idn.count_within(r.rows)
    # The same seed, the same search.
    again = idn.identify("shared friction", samples=2, starts=1, evaluations=3, seed=1)
    assert again.plant == r.plant and again.objective == r.objective
    c = idn.conflicts(r.history)
    assert c["evaluations"] == r.evaluations
    assert c["best"]["within"] == max(h["within"] for h in r.history)
    for g in idn.GROUPS:
        got = c[f"with all of {g}"]
        assert got is None or not set(idn.GROUPS[g]) & set(got["missed"])
    with pytest.raises(ValueError, match="structure"):
        idn.identify("no such structure")


def test_a_left_out_measurement_costs_nothing():
    rows = idn.evaluate(dict(na.paper.PLANTS["calibrated"]))
    ku1 = [m.name for m in idn.MEASUREMENTS if m.kind == "ku" and m.joint == 0]
    full = idn.objective(rows, prior=None)
    left = idn.objective(rows, prior=None, exclude=ku1)
    band = math.log1p(idn.TOLERANCE)
    by = {r["name"]: r for r in rows}
    cost = sum((abs(math.log1p(by[n]["residual"])) - band) ** 2 for n in ku1)
    assert full - left == pytest.approx(cost, rel=1e-12)


def test_runs_made_already_stand_in_for_the_identifications_own(monkeypatch):
    # reproduce hands evaluate its Fig. 3 runs (with traces, for the figures) and one set of
    # Table 2 experiments to evaluate and readings: the same rows, bit for bit, and nothing run
    # again.
    name = "calibrated"
    plant = dict(na.paper.PLANTS[name])
    rows = idn.evaluate(plant)
    base = dict(zip(na.paper.BASELINES, na.run_many(
        [na.paper.baseline(n, plant=name) for n in na.paper.BASELINES], trials=3,
        traces=True, trace_every=10), strict=True))
    with ThreadPoolExecutor(2) as pool:
        zn = idn.table2_jobs(plant, pool)
        ran = []
        real = idn.run_many
        monkeypatch.setattr(idn, "run_many", lambda cfgs, *a, **k: ran.extend(cfgs) or real(
            cfgs, *a, **k))
        assert idn.evaluate(plant, executor=pool, baselines=base, zn=zn) == rows
        assert ran == []
        # A longer run stands in by its first trials; a part given, the rest is run.
        longer = na.run(na.paper.baseline("pid_tuned", plant=name), trials=5)
        assert idn.evaluate(plant, executor=pool, baselines={"pid_tuned": longer},
                            zn=zn) == rows
        assert [c.name for c in ran] == ["backstepping", "pid_pretuned"]
        # The given Table 2 results are the readings' default row (a marked stand-in shows).
        marked = {k: {**f.result(), "bracket": "given"} for k, f in zn.items()}
        got = idn.readings(plant, executor=pool, known={idn.ZNReading(): marked})
        default = next(iter(idn.READINGS))
        assert {r["bracket"] for r in got if r["reading"] == default} == {"given"}
        assert all(r.get("bracket") != "given" for r in got if r["reading"] != default)
    with pytest.raises(ValueError, match="another configuration"):
        idn.evaluate(plant, baselines={"backstepping": base["pid_tuned"]})
    with pytest.raises(ValueError, match="not 3"):
        idn.evaluate(plant, baselines={"pid_tuned": longer.head(2)})
    with pytest.raises(ValueError, match="none of Fig. 3"):
        idn.evaluate(plant, baselines={"pid": base["pid_tuned"]})
    with pytest.raises(ValueError, match="every"):
        idn.evaluate(plant, zn={(0, 0.0): marked[(0, 0.0)]})
