"""The side-by-side of the paper's controller and reinforcement learning (`neuroadaptive rl`,
extra [rl]): per 20 s trial of experience, how do the CMAC and a residual policy compare?

For each named plant (`paper.PLANTS`), on experiment 4's configuration:

- the CMAC learner: the `robust` variant (the project's recommended update, docs/paper.md
  R1-R5) for `budget_trials` trials, its RMS per trial;
- the residual learner: PPO (stable-baselines3) on `neuroadaptive/FlexibleArmResidual-v0` at
  the network's 50 Hz, for the same number of trials of experience (`budget_trials` episodes of
  one trial each, `N_ENVS` at a time). Its RMS per trial of experience is that of the
  exploring policy in training (each trial it lived), and after every update that of the
  deterministic policy on one trial of the training plant;
- both on a held-out plant drawn from `UNCERTAIN`'s plant fields (`HELD_OUT`,
  `longrun.PLANT_UNCERTAIN`: the velocity filter's cutoff is the controller's, not the
  plant's): the policy frozen, the CMAC going on adapting from its trained weights for
  `HELD_TRIALS` trials, as each would on a robot;
- the backstepping baseline on both plants, and the wall and CPU time of each learner.

Both learners sit on one fast loop, the `robust` preset's (its velocity filter, `plant`): the
residual policy's base controller and the baseline are the backstepping loop that the CMAC
runs beside, so the two differ only in what learns.

Why PPO (the choice is the issue's, the reasons here): it starts exactly at the baseline (the
Gaussian policy's mean is the output of a layer initialised at gain 0.01, its spread
`exp(LOG_STD_INIT)`), which residual RL asks of the learner; it learns from whole
trials of a batch of sub-environments, which the Rust vector environment gives cheaply; and
its few gradient steps per trial keep the study's compute within minutes on a CPU. An
off-policy learner (SAC, TD3, as in Johannink et al.) may use each trial better but costs one
gradient step per agent step (300,000 at the default budget). docs/rl.md reports the run.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from neuroadaptive import _core, paper
from neuroadaptive._progress import Progress
from neuroadaptive.envs.arm import FlexibleArmVectorEnv
from neuroadaptive.experiment import ExperimentConfig, run
from neuroadaptive.longrun import PLANT_UNCERTAIN, loop_changes
from neuroadaptive.sweep import apply_draw, draw

#: Sub-environments PPO collects trials from at once (one trial each per update).
N_ENVS = 10
#: The spread of the residual at the start, exp(-2) = 0.14 N m (the torque is +-1 N m).
LOG_STD_INIT = -2.0
#: PPO's settings beside stable-baselines3's defaults (n_steps is one trial).
PPO_SETTINGS: dict[str, Any] = {"batch_size": 500, "n_epochs": 10, "learning_rate": 3e-4,
                                "gamma": 0.98, "gae_lambda": 0.95, "clip_range": 0.2}
#: The held-out plant: Monte Carlo sample `sample` of `PLANT_UNCERTAIN` with seed `seed`.
HELD_OUT = {"seed": 1, "sample": 0}
#: Trials on the held-out plant: the CMAC adapts through them; the frozen policy repeats one.
HELD_TRIALS = 10


def plant(name: str) -> ExperimentConfig:
    """Experiment 4 on the named plant of `paper.PLANTS`, with the fast loop of its `robust`
    variant (the preset's velocity filter), which the CMAC runs beside."""
    if name not in paper.PLANTS:
        raise ValueError(f"plants: must be names of paper.PLANTS "
                         f"({', '.join(map(repr, paper.PLANTS))}), got {name!r}")
    cfg = paper.experiment(4, plant=name, name=f"experiment 4, {name}")
    return cfg.replace(**loop_changes(paper.variant(cfg, "robust"), cfg))


def held_out(base: ExperimentConfig) -> tuple[ExperimentConfig, dict[str, Any]]:
    """`base` on the held-out plant, and the fields that make it: the drawn ones as
    `apply_draw` made them consistent, and any field that it changed besides (the static
    friction lifted to a drawn Coulomb level), so that `base.replace(**fields)` is it."""
    held = apply_draw(base, draw(PLANT_UNCERTAIN, base, HELD_OUT["seed"], HELD_OUT["sample"]))
    before, after = base.to_dict(full=True), held.to_dict(full=True)
    fields = {k: v for k, v in after.items() if v != before[k] or k in PLANT_UNCERTAIN}
    return held, fields


class _Clock:
    """Wall and CPU seconds since construction, less the `paused` spans."""

    def __init__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        self.off_wall = self.off_cpu = 0.0

    def pause(self) -> tuple[float, float]:
        return time.perf_counter(), time.process_time()

    def resume(self, mark: tuple[float, float]) -> None:
        self.off_wall += time.perf_counter() - mark[0]
        self.off_cpu += time.process_time() - mark[1]

    def read(self) -> dict[str, float]:
        return {"wall_s": time.perf_counter() - self.wall - self.off_wall,
                "cpu_s": time.process_time() - self.cpu - self.off_cpu}


def cmac_side(base: ExperimentConfig, trials: int, held: ExperimentConfig) -> dict[str, Any]:
    """The CMAC's run (the `robust` variant), then HELD_TRIALS trials on `held` from its
    trained weights, still adapting."""
    cfg = paper.variant(base, "robust")
    clock = _Clock()
    with tempfile.TemporaryDirectory() as d:
        ckpt = Path(d) / "cmac.ckpt"
        res = run(cfg, trials, checkpoint=ckpt, checkpoint_every=trials)
        cost = clock.read()
        trained = _core.Simulation(cfg.build_arm(), cfg.core_config())
        trained.load(ckpt)
    hcfg = paper.variant(held, "robust")
    sim = _core.Simulation(hcfg.build_arm(), hcfg.core_config())
    sim.weights = trained.weights
    held_rms = []
    for _ in range(HELD_TRIALS):
        out = sim.run_trial()
        if out is None or out[0] is None:
            break
        held_rms.append(math.degrees(out[0]["rms"]))
    w = trained.weights
    return {"config": cfg.name, "rms_deg": res.rms_deg.tolist(), "diverged": res.diverged,
            "final_rms_deg": res.final_rms_deg, "best_rms_deg": res.best_rms_deg,
            "held_out_rms_deg": held_rms, **cost,
            "compute": {"weights": int(w.size) if w is not None else 0,
                        "updates": int(trials * cfg.trial_steps // cfg.period_steps)}}


def _evaluate(model: Any, envs: FlexibleArmVectorEnv) -> list[float]:
    """One trial of the deterministic policy on each sub-environment: its RMS (deg)."""
    obs, _ = envs.reset()
    done = np.zeros(envs.num_envs, dtype=bool)
    rms = np.full(envs.num_envs, math.nan)
    for _ in range(envs.episode_steps):
        action, _ = model.predict(obs, deterministic=True)
        obs, _, term, trunc, info = envs.step(action)
        ended = (term | trunc) & ~done
        rms[ended] = np.where(term[ended], math.inf, info["rms_deg"][ended])
        done |= ended
    return rms.tolist()


def rl_side(base: ExperimentConfig, trials: int, held: dict[str, Any], *, seed: int = 0,
            bar: Progress | None = None) -> dict[str, Any]:
    """PPO's residual policy trained for `trials` trials of experience on `base`; the
    deterministic policy before every update and at the end, on `base` and on `base` with
    the `held` plant fields."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from neuroadaptive.envs.sb3 import Sb3VecEnv

    torch.set_num_threads(1)
    n_envs = max(d for d in range(1, N_ENVS + 1) if trials % d == 0)
    venv = FlexibleArmVectorEnv(n_envs, base, action="residual", threads=1)
    env = VecNormalize(Sb3VecEnv(venv), norm_obs=False, norm_reward=True,
                       gamma=PPO_SETTINGS["gamma"])
    env.seed(seed)
    evaluation = FlexibleArmVectorEnv(2, base, action="residual", threads=1)
    evaluation.reset(options={"plant": held, "reset_mask": np.array([False, True])})
    batch = min(PPO_SETTINGS["batch_size"], n_envs * venv.episode_steps)
    settings = {**PPO_SETTINGS, "batch_size": batch}
    model = PPO("MlpPolicy", env, n_steps=venv.episode_steps, seed=seed, device="cpu",
                policy_kwargs={"net_arch": [64, 64], "log_std_init": LOG_STD_INIT}, **settings)
    clock = _Clock()
    curve: dict[str, list[float]] = {"trials": [], "eval_rms_deg": [], "held_out_rms_deg": []}
    lived: list[float] = []

    def evaluate() -> None:
        mark = clock.pause()
        rms = _evaluate(model, evaluation)
        curve["trials"].append(len(lived))
        curve["eval_rms_deg"].append(rms[0])
        curve["held_out_rms_deg"].append(rms[1])
        clock.resume(mark)

    class Record(BaseCallback):
        def _on_rollout_start(self) -> None:
            evaluate()

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done:  # a diverged (terminated) trial counts as infinite RMS
                    lived.append(info["rms_deg"] if info["TimeLimit.truncated"] else math.inf)
                    if bar is not None:
                        bar.advance(rms=lived[-1])
            return True

    model.learn(total_timesteps=trials * venv.episode_steps, callback=Record())
    cost = clock.read()
    evaluate()
    params = sum(p.numel() for p in model.policy.parameters())
    updates = trials // n_envs
    return {"algorithm": "PPO", "n_envs": n_envs,
            "settings": {**settings, "log_std_init": LOG_STD_INIT, "net_arch": [64, 64]},
            "lived_rms_deg": lived, **curve,
            "final_rms_deg": curve["eval_rms_deg"][-1],
            "held_out_frozen_rms_deg": curve["held_out_rms_deg"][-1], **cost,
            "compute": {"parameters": int(params), "updates": updates,
                        "gradient_steps": updates * settings["n_epochs"]
                        * math.ceil(n_envs * venv.episode_steps / batch),
                        "agent_steps": trials * venv.episode_steps}}


def baseline_rms(cfg: ExperimentConfig) -> float:
    """The backstepping baseline's RMS on `cfg`'s plant (one trial, deg)."""
    return float(run(cfg.replace(network=False), trials=1).rms_deg[0])


def study(out: str | os.PathLike[str], *, budget_trials: int = 300,
          plants: Sequence[str] | None = None, seed: int = 0,
          progress: bool = False) -> dict[str, Any]:
    """Runs the side-by-side on each named plant (default: every `paper.PLANTS` entry) and
    writes `out`/rl.json, rl.md and rl.png. Returns what rl.json holds."""
    if not isinstance(budget_trials, int) or budget_trials < 1:
        raise ValueError(f"budget_trials: must be an int >= 1, got {budget_trials!r}")
    names = list(paper.PLANTS) if plants is None else list(plants)
    bases = {name: plant(name) for name in names}
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, Any] = {}
    with Progress(len(names) * budget_trials, "PPO trials", progress, unit="trial") as bar:
        for name, base in bases.items():
            held, fields = held_out(base)
            rows[name] = {
                "plant": dict(paper.PLANTS[name]), "config": base.to_dict(),
                "held_out_plant": fields,
                "baseline_rms_deg": baseline_rms(base),
                "held_out_baseline_rms_deg": baseline_rms(held),
                "cmac": cmac_side(base, budget_trials, held),
                "rl": rl_side(base, budget_trials, fields, seed=seed, bar=bar),
            }
    data = {"budget_trials": budget_trials, "seed": seed, "held_out": HELD_OUT,
            "held_trials": HELD_TRIALS, "plants": rows, "version": _core.__version__}
    (out / "rl.json").write_text(json.dumps(data, indent=1))
    figure(data, out / "rl.png")
    (out / "rl.md").write_text(table(data))
    return data


def table(data: dict[str, Any]) -> str:
    """The study's numbers as a markdown table, one row per plant and learner."""
    lines = [f"Budget: {data['budget_trials']} trials of 20 s per learner; held-out plant: "
             f"`PLANT_UNCERTAIN` sample {data['held_out']['sample']} of seed "
             f"{data['held_out']['seed']}; both learners and the baseline on the `robust` "
             f"preset's fast loop.", "",
             "| plant | learner | final RMS (deg) | best RMS (deg) | held-out RMS (deg) | "
             "wall (s) | CPU (s) | compute |", "|---|---|---:|---:|---:|---:|---:|---|"]
    for name, row in data["plants"].items():
        lines.append(f"| {name} | backstepping alone | {row['baseline_rms_deg']:.3f} | | "
                     f"{row['held_out_baseline_rms_deg']:.3f} | | | |")
        c, r = row["cmac"], row["rl"]
        held = c["held_out_rms_deg"]
        lines.append(
            f"| {name} | CMAC (`robust`) | {_num(c['final_rms_deg'])} | "
            f"{_num(c['best_rms_deg'])} | {_num(held[0] if held else None)} -> "
            f"{_num(held[-1] if held else None)} (adapting, {len(held)} trials) | "
            f"{c['wall_s']:.1f} | {c['cpu_s']:.1f} | {c['compute']['weights']:,} weights, "
            f"{c['compute']['updates']:,} updates |")
        lines.append(
            f"| {name} | PPO residual | {_num(r['final_rms_deg'])} | "
            f"{_num(min(r['eval_rms_deg']))} | {_num(r['held_out_frozen_rms_deg'])} (frozen) | "
            f"{r['wall_s']:.1f} | {r['cpu_s']:.1f} | {r['compute']['parameters']:,} "
            f"parameters, {r['compute']['gradient_steps']:,} gradient steps |")
    return "\n".join(lines) + "\n"


def _num(v: float | None) -> str:
    return "-" if v is None else "diverged" if math.isinf(v) else f"{v:.3f}"


def figure(data: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    """RMS per trial of experience: the CMAC, PPO's exploring and deterministic policies, and
    the baseline, one panel per plant."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(data["plants"])
    fig, axes = plt.subplots(1, len(names), figsize=(6 * len(names), 4), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        row = data["plants"][name]
        c, r = row["cmac"], row["rl"]
        ax.plot(np.arange(1, len(c["rms_deg"]) + 1), c["rms_deg"], label="CMAC (robust)")
        lived = np.asarray(r["lived_rms_deg"], dtype=float)
        ax.plot(np.arange(1, lived.size + 1), lived, ".", ms=2, alpha=0.4,
                label="PPO residual, exploring (each training trial)")
        ax.plot(r["trials"], r["eval_rms_deg"], "o-", ms=3,
                label="PPO residual, deterministic (after each update)")
        ax.axhline(row["baseline_rms_deg"], color="k", ls="--", lw=1,
                   label="backstepping alone")
        ax.set_yscale("log")
        ax.set_xlabel("trials of experience (20 s each)")
        ax.set_ylabel("RMS error (deg)")
        ax.set_title(f"experiment 4, {name} plant")
        ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
