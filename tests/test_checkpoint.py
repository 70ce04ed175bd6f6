"""Checkpoints: the shared file format, bit-identical resume of controllers and runs (in a new
process, after kill -9), refusal of every damaged or foreign file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import neuroadaptive as na
import numpy as np
import pytest

FIXTURE = Path(__file__).parent / "fixtures" / "cmac_v1.nacmac"


def small(**changes: object) -> na.ExperimentConfig:
    """A fast configuration: one-second trials, a small network, the robust variant."""
    cfg = na.paper.variant(na.paper.experiment(4), "robust")
    return cfg.replace(**{"period_s": 1.0, "layers": 24, "memory": 3000, **changes})


def test_a_cmac_file_of_the_old_format_still_loads() -> None:
    old = na.Cmac.load(FIXTURE)
    ref = na.Cmac([-1.0, 0.0], [1.0, 2.0], outputs=2, layers=8, quantization=4, memory=64,
                  norm=0.1, seed=9)
    ref.weights = np.sin(np.arange(128) * 0.37).reshape(64, 2)
    assert np.array_equal(old.weights, ref.weights)
    assert np.array_equal(old.displacement, ref.displacement)
    for x in ([0.3, 1.7], [-0.99, 0.01]):
        assert old.output(x).tobytes() == ref.output(x).tobytes()


def test_cmac_files_are_the_shared_format_and_damage_is_refused(tmp_path: Path) -> None:
    c = na.Cmac.load(FIXTURE)
    p = tmp_path / "c.bin"
    c.save(p)
    data = p.read_bytes()
    assert data[:8] == b"\x89NACKPT\n" and data[12:16] == b"CMAC"
    assert np.array_equal(na.Cmac.load(p).weights, c.weights)
    for cut in (0, 5, 20, 60, len(data) // 2, len(data) - 1):
        p.write_bytes(data[:cut])
        with pytest.raises(ValueError, match="truncated"):
            na.Cmac.load(p)
    bad = bytearray(data)
    bad[len(data) // 2] ^= 0x01
    p.write_bytes(bytes(bad))
    with pytest.raises(ValueError, match="checksum"):
        na.Cmac.load(p)


def _drive(ctrl: na.MultirateController, start: int, stop: int) -> list[bytes]:
    """Steps a controller on a simple synthetic measurement; the torques as bytes."""
    out = []
    dt = 1.0 / 2000
    for i in range(start, stop):
        x = 0.3 * np.sin(0.7 * i * dt)
        meas = np.array([x, -0.5 * x, 1.01 * x, -0.49 * x])
        out.append(ctrl.step(i * dt, meas).tobytes())
    return out


@pytest.mark.parametrize("update", na.UPDATE_RULES)
@pytest.mark.parametrize("robust", na.ROBUST_MODIFICATIONS
                         + ("output_smoothing+error_normalized+projection+credit",))
def test_controller_resume_is_bit_identical(tmp_path: Path, update: str, robust: str) -> None:
    cfg = small(update=update, robust=robust, deadzone=1e-4, w_max=0.5, smoothing=0.01,
                epsilon=0.5)
    whole = na.MultirateController(cfg.core_config())
    ref = _drive(whole, 0, 300)
    first = na.MultirateController(cfg.core_config())
    got = _drive(first, 0, 130)
    first.save(tmp_path / "ctrl.ckpt")
    second = na.MultirateController(cfg.core_config(), on_fault="hold")  # policy may differ
    second.load(tmp_path / "ctrl.ckpt")
    got += _drive(second, 130, 300)
    assert got == ref
    assert whole.weights is not None and second.weights is not None
    assert whole.weights.tobytes() == second.weights.tobytes()
    assert second.steps == whole.steps


@pytest.mark.parametrize("option", [{"network_filter_omega_f": 2 * np.pi * 12.5},
                                    {"link_error": 0.3}, {"mean_error": True},
                                    {"mean_error": True,
                                     "network_filter_omega_f": 2 * np.pi * 12.5},
                                    {"rms_norm": True},
                                    {"mean_error": True, "rms_norm": True, "link_error": 0.3}],
                         ids=["own filter", "link error", "mean error", "mean error, own filter",
                              "RMS norm", "mean error, RMS norm, link error"])
def test_a_controller_with_a_network_option_resumes_bit_identically(
        tmp_path: Path, option: dict[str, float]) -> None:
    cfg = small(**option)
    whole = na.MultirateController(cfg.core_config())
    ref = _drive(whole, 0, 300)
    first = na.MultirateController(cfg.core_config())
    got = _drive(first, 0, 130)
    first.save(tmp_path / "ctrl.ckpt")
    second = na.MultirateController(cfg.core_config())
    second.load(tmp_path / "ctrl.ckpt")
    got += _drive(second, 130, 300)
    assert got == ref
    assert whole.weights is not None and second.weights is not None
    assert whole.weights.tobytes() == second.weights.tobytes()
    # Without the option it is another controller, which learns otherwise (the torque of this
    # synthetic drive saturates), and the checkpoint is refused.
    plain = na.MultirateController(small().core_config())
    _drive(plain, 0, 300)
    assert plain.weights is not None and plain.weights.tobytes() != whole.weights.tobytes()
    plain = na.MultirateController(small().core_config())
    with pytest.raises(ValueError, match="configuration"):
        plain.load(tmp_path / "ctrl.ckpt")


def test_a_damaged_or_foreign_controller_checkpoint_restores_nothing(tmp_path: Path) -> None:
    cfg = small()
    ctrl = na.MultirateController(cfg.core_config())
    _drive(ctrl, 0, 200)
    p = tmp_path / "ctrl.ckpt"
    ctrl.save(p)
    data = p.read_bytes()
    target = na.MultirateController(cfg.core_config())
    _drive(target, 0, 50)
    before = target.weights.copy() if target.weights is not None else None
    cases: list[tuple[bytes, str]] = [(data[:cut], "truncated")
                                      for cut in (3, 17, 39, 1000, len(data) - 8)]
    for at in (20, 100, len(data) // 2, len(data) - 20):
        flipped = bytearray(data)
        flipped[at] ^= 0x20
        cases.append((bytes(flipped), "corrupted"))
    version = bytearray(data)
    version[8] = 7
    cases.append((bytes(version), "version 7"))
    for blob, needle in cases:
        p.write_bytes(blob)
        with pytest.raises(ValueError, match=needle):
            target.load(p)
        assert target.weights is not None and before is not None
        assert np.array_equal(target.weights, before), needle
        assert target.steps == 50
    p.write_bytes(data)
    other = na.MultirateController(small(seed=5).core_config())
    with pytest.raises(ValueError, match="wrong configuration.*seed: 0.*seed: 5"):
        other.load(p)
    sim = na.Simulation(cfg.build_arm(), cfg.core_config())
    with pytest.raises(ValueError, match="wrong kind of file"):
        sim.load(p)


def test_run_resumes_bit_identically_and_refuses_another_configuration(tmp_path: Path) -> None:
    cfg = small(update="simpson")
    whole = na.run(cfg, trials=8)
    p = tmp_path / "run.ckpt"
    part = na.run(cfg, trials=3, checkpoint=p, checkpoint_every=2)
    assert part.trials == 3
    resumed = na.run(cfg, trials=8, checkpoint=p, checkpoint_every=2)
    for name in ("rms_deg", "rms_joint_deg", "max_weight", "max_error_deg", "clamps"):
        assert getattr(resumed, name).tobytes() == getattr(whole, name).tobytes(), name
    again = na.run(cfg.replace(name="renamed"), trials=8, checkpoint=p)  # done: just read
    assert again.rms_deg.tobytes() == whole.rms_deg.tobytes()
    with pytest.raises(ValueError, match=r"wrong configuration.*gamma"):
        na.run(cfg.replace(gamma=0.3), trials=8, checkpoint=p)
    with pytest.raises(ValueError, match="more than trials=4"):
        na.run(cfg, trials=4, checkpoint=p)
    with pytest.raises(ValueError, match="traces"):
        na.run(cfg, trials=8, checkpoint=tmp_path / "t.ckpt", traces=True)
    data = p.read_bytes()
    for cut in (10, 33, len(data) // 3, len(data) - 3):
        p.write_bytes(data[:cut])
        with pytest.raises(ValueError, match="truncated"):
            na.run(cfg, trials=8, checkpoint=p)


_CHILD = """
import sys, neuroadaptive as na
cfg = na.ExperimentConfig.from_dict(__import__("json").loads(sys.argv[1]))
na.run(cfg, trials=int(sys.argv[2]), checkpoint=sys.argv[3], checkpoint_every=1)
"""


def test_kill_9_during_a_checkpointed_run_then_resume_gives_the_same_result(
        tmp_path: Path) -> None:
    # Large enough a network that each checkpoint write takes a while (kills land mid-write
    # too), small trials so the test is quick.
    cfg = small(layers=100, memory=40_000, period_s=0.5)
    trials = 40
    whole = na.run(cfg, trials=trials)
    p = tmp_path / "run.ckpt"
    args = [sys.executable, "-c", _CHILD, json.dumps(cfg.to_dict()), str(trials), str(p)]
    rng = np.random.default_rng(1)
    kills = 0
    for _ in range(4):
        child = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 60
        while not p.exists() and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(float(rng.uniform(0.0, 0.08)))
        if child.poll() is None:
            os.kill(child.pid, signal.SIGKILL)
            kills += 1
        child.wait()
        assert child.returncode in (0, -signal.SIGKILL), child.stderr.read() if child.stderr else ""
        if child.stderr:
            child.stderr.close()
    assert kills >= 1
    resumed = na.run(cfg, trials=trials, checkpoint=p)
    assert resumed.trials == trials
    assert resumed.rms_deg.tobytes() == whole.rms_deg.tobytes()
    assert resumed.max_weight.tobytes() == whole.max_weight.tobytes()


def test_resume_in_a_new_process_is_bit_identical(tmp_path: Path) -> None:
    cfg = small(update="trapezoid", robust="e_mod")
    whole = na.run(cfg, trials=6)
    p = tmp_path / "run.ckpt"
    na.run(cfg, trials=2, checkpoint=p)
    code = (_CHILD.replace("checkpoint_every=1)", "checkpoint_every=1)\n")
            + "r = na.run(cfg, trials=int(sys.argv[2]), checkpoint=sys.argv[3])\n"
            + "print(r.rms_deg.tobytes().hex())")
    out = subprocess.run([sys.executable, "-c", code, json.dumps(cfg.to_dict()), "6", str(p)],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == whole.rms_deg.tobytes().hex()


def test_a_sweep_row_resumes_inside_the_row(tmp_path: Path) -> None:
    from neuroadaptive.sweep import row_checkpoint, run_config

    config = small().to_dict()
    plain = run_config(config, 6)
    ckdir = tmp_path / "ck"
    path = row_checkpoint(ckdir, config, 6)
    ckdir.mkdir()
    na.run(na.ExperimentConfig.from_dict(config), trials=6, checkpoint=path)  # finished...
    data = path.read_bytes()
    na.run(na.ExperimentConfig.from_dict(config), trials=3,
           checkpoint=tmp_path / "half.ckpt")  # ...and half-way, as if killed
    (tmp_path / "half.ckpt").replace(path)
    row = run_config(config, 6, checkpoint_dir=ckdir, checkpoint_every=1)
    assert row["error"] is None and row["final_rms_deg"] == plain["final_rms_deg"]
    assert row["trials"] == 6 and not path.exists(), "the finished row removes its checkpoint"
    assert len(data) > 0


def test_the_cli_run_checkpoints_and_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                             ) -> None:
    from neuroadaptive.cli import main

    p = tmp_path / "cli.ckpt"
    common = ["run", "--variant", "robust", "--set", "period_s=1.0", "--set", "layers=24",
              "--set", "memory=3000", "--quiet", "--json", "--checkpoint", str(p),
              "--checkpoint-every", "1"]
    assert main([*common, "--trials", "2"]) == 0
    assert p.exists()
    capsys.readouterr()
    assert main([*common, "--trials", "4"]) == 0
    resumed = json.loads(capsys.readouterr().out)
    whole = na.run(small(), trials=4)
    assert resumed["rms_deg"] == whole.rms_deg.tolist()
