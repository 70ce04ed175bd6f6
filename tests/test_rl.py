"""The stable-baselines3 adapter and `neuroadaptive rl` (extra [rl]; skipped without it), and
the command's message when the extra is missing."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import neuroadaptive as na
import numpy as np
import pytest
from neuroadaptive import cli

pytest.importorskip("gymnasium")


def test_rl_without_the_extra_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch,
                                                     tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    assert cli.main(["rl", "--out", str(tmp_path), "--budget-trials", "1"]) == 2
    assert 'pip install "neuroadaptive[rl]"' in capsys.readouterr().err


@pytest.mark.parametrize("plant", sorted(na.paper.PLANTS))
def test_the_held_out_fields_make_the_held_out_plant(plant: str) -> None:
    # The study hands the fields to the environment's reset(options={"plant": ...}), which
    # checks them as a configuration: they must be the consistent draw (static friction never
    # below a drawn Coulomb level), and make exactly the held-out plant.
    from neuroadaptive.envs.study import held_out
    from neuroadaptive.longrun import PLANT_UNCERTAIN

    base = na.paper.experiment(4, plant=plant)
    held, fields = held_out(base)
    assert base.replace(**fields) == held
    assert held != base and set(PLANT_UNCERTAIN) <= set(fields)
    assert held.filter_omega_f == base.filter_omega_f  # the cutoff is the controller's
    for s, c in zip(held.rotor_static, held.rotor_coulomb, strict=True):
        assert s == 0 or s >= c


def test_the_adapter_resets_in_the_ending_step_with_the_terminal_observation() -> None:
    pytest.importorskip("stable_baselines3")
    from neuroadaptive.envs import FlexibleArmVectorEnv
    from neuroadaptive.envs.sb3 import Sb3VecEnv

    cfg = na.paper.experiment(4, period_s=0.2)  # 10 agent steps per episode
    ref = FlexibleArmVectorEnv(3, cfg, action="residual")
    env = Sb3VecEnv(FlexibleArmVectorEnv(3, cfg, action="residual"))
    env.seed(5)
    start = env.reset()
    np.testing.assert_array_equal(start, ref.reset(seed=5)[0])
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, (3, 2)).astype(np.float32)
        env.step_async(a)
        obs, rewards, dones, infos = env.step_wait()
        want_obs, want_r, _, trunc, info = ref.step(a)
        np.testing.assert_array_equal(rewards, want_r.astype(np.float32))
        assert [i["tracking"] for i in infos] == info["tracking"].tolist()
    assert dones.all() and trunc.all()
    for i in range(3):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], want_obs[i])
        assert infos[i]["TimeLimit.truncated"] is True
    np.testing.assert_array_equal(obs, start)  # reset at once, in the ending step
    env.step_async(np.zeros((3, 2), np.float32))
    _, rewards, dones, _ = env.step_wait()
    assert not dones.any() and np.all(rewards < 0)  # a real step, not NEXT_STEP's reset
    assert env.get_attr("ctrl_dt") == [0.02] * 3


def test_rl_smoke_run_writes_its_numbers(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    assert cli.main(["rl", "--out", str(tmp_path), "--budget-trials", "3", "--quiet"]) == 0
    data = json.loads((tmp_path / "rl.json").read_text())
    assert (tmp_path / "rl.png").stat().st_size > 10_000
    assert "| calibrated | PPO residual |" in (tmp_path / "rl.md").read_text()
    row = data["plants"]["calibrated"]
    cmac, rl = row["cmac"], row["rl"]
    assert len(cmac["rms_deg"]) == 3 and len(rl["lived_rms_deg"]) == 3
    assert rl["compute"]["agent_steps"] == 3000 and rl["trials"] == [0, 3]
    # Both learners and the baseline on the preset's fast loop: its 25 Hz velocity filter.
    loop = {"filter_omega_f": 2 * math.pi * na.paper.ROBUST["filter_hz"]}
    assert data["plants"]["identified"]["config"]["filter_omega_f"] == loop["filter_omega_f"]
    want = na.run(na.paper.baseline("backstepping", "calibrated", **loop), trials=1).rms_deg[0]
    assert math.isclose(row["baseline_rms_deg"], want, rel_tol=1e-12)
    # The untrained policy starts near the baseline (its mean residual is nearly zero).
    assert abs(rl["eval_rms_deg"][0] - want) < 0.1 * want
    assert cmac["final_rms_deg"] < want  # the CMAC learns within three trials
    assert len(cmac["held_out_rms_deg"]) == data["held_trials"]
    assert all(math.isfinite(v) for v in (*rl["eval_rms_deg"], *rl["held_out_rms_deg"]))
