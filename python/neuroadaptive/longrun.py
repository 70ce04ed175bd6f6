"""The long run: does the learning last? Thousands of trials of every robust modification.

`longrun(out, trials=2000)` runs experiments 2 and 4 (calibrated plant, encoders and velocity
filter on, only u_k learning) under every robust modification and under sigma-modification at
nu = 0.001, 0.002, 0.005, 0.01, beside the ideal-sensor run (what the network reaches without
measurement noise), plus a seeded Monte Carlo of the `robust` variant over `PLANT_UNCERTAIN`.
Every run goes through `neuroadaptive.sweep` (a local Dask cluster by default, one for the whole
study; rows stream to CSV files in `out` and a rerun resumes them). Writes `longrun.md`,
`longrun.json` and figures. `tune()` (kappa and nu on the calibrated plant) and `tune_preset()`
(the learning rate, the filter cutoff and kappa at it, on plants drawn with seeds of their own)
are the rerunnable procedures behind `paper.ROBUST`.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from neuroadaptive import _core, paper
from neuroadaptive.experiment import ExperimentConfig
from neuroadaptive.sweep import UNCERTAIN, _close, _default_executor, sweep

#: The experiments of the study (Table 5): 100 Hz with 200 layers, 50 Hz with 400.
EXPERIMENTS = (2, 4)
#: Sigma-modification's leakage values of the study.
SIGMA_NU = (0.001, 0.002, 0.005, 0.01)
#: One representative setting of each simple modification, on the `learning` variant
#: (nu = 0.001, only u_k learns). The values are of the order that quick trials show to learn
#: at all; none is tuned to the long run: e-modification nu ||zeta|| with nu = 0.03; a deadzone
#: of 0.02 on ||zeta|| (the scale of the encoder-quantised errors); projection onto
#: |w| <= 0.15 (the largest weight of a network that learned without noise, about 0.09, with
#: room); smoothing gain 0.01 (neighbour differences pulled together at 5 % of the
#: learning rate per update).
SIMPLE: dict[str, dict[str, Any]] = {
    "e_mod": {"robust": "e_mod", "nu": 0.03},
    "deadzone": {"robust": "deadzone", "deadzone": 0.02},
    "projection": {"robust": "projection", "w_max": 0.15},
    "smoothing": {"robust": "smoothing", "smoothing": 0.01},
}
#: The acceptance of a run that "learns and lasts", used for the verdicts and the Monte Carlo:
#: final (mean of the last 10 trials) within 1.5 x the run's best; no upward trend (the last
#: tenth within 10 % of the middle tenth); max |w| at the end within 1.25 x its value at the
#: middle trial; no divergence.
LASTS = {"final_over_best": 1.5, "trend": 1.10, "weight_growth": 1.25}
#: The tuning grid of `tune` (kappa of `paper.robust_changes`, and the leakage nu).
TUNING_GRID = {"kappa": (1e-4, 2e-4, 4e-4, 1e-3, 2e-3), "nu": (0.0, 0.001)}


#: The learning-speed test of the Monte Carlo and of `tune_preset`: a run *learns* when its RMS
#: reaches at most `fraction` x its own baseline (backstepping without the network, same
#: plant) within `trials` trials.
LEARNS: dict[str, Any] = {"fraction": 0.25, "trials": 150}
#: The seed of the plants `tune_preset` draws from `sweep.UNCERTAIN`: not the Monte Carlo's
#: (`montecarlo(seed=0)`), so the preset is never judged on the plants it was chosen on.
TUNING_SEED = 1000
#: A `tune_preset` candidate set: label -> (modifications added to output smoothing and the
#: projection, changes: `paper.robust_changes`' `kappa` and `filter_hz`, then config fields).
Candidates = dict[str, tuple[tuple[str, ...], dict[str, Any]]]
#: The `robust` variant the first rounds of `tune_preset` (the rate, then the filter) were
#: measured on: output smoothing with kappa = 2e-3 at the default 12.5 Hz filter. Their
#: candidates keep it, so that each round reruns as it ran.
FIRST_ROUNDS: dict[str, Any] = {"kappa": 2e-3, "filter_hz": None, "network_filter_hz": None,
                                "link_error": None, "mean_error": False,
                                "rms_norm": False}
#: The candidates `tune_preset` measures side by side, each on top of the `robust` variant
#: (`FIRST_ROUNDS`' smoothing and the projection bound of `paper.robust_changes`).
#: `gamma` is the delta rule's (an integrated rule takes gamma / h). `error_normalized`'s rate
#: is gamma / (epsilon + ||zeta||): at zero error gamma / epsilon.
CANDIDATES: Candidates = {
    "fixed gamma 0.2": ((), {**FIRST_ROUNDS, "gamma": 0.2}),
    "error_normalized eps 0.1, gamma 0.2": (("error_normalized",),
                                            {**FIRST_ROUNDS, "gamma": 0.2, "epsilon": 0.1}),
    "nlms eps 1e-4, gamma 0.004": (("normalized",),
                                   {**FIRST_ROUNDS, "gamma": 0.004, "epsilon": 1e-4}),
    "credit, gamma 0.2": (("credit",), {**FIRST_ROUNDS, "gamma": 0.2}),
}

#: The selection tests of `tune_preset`: a run counts if it learns, or (strict) learns and lasts.
TUNE_TESTS = ("learns", "strict")


#: The seed of the plants the rate candidates of `RATE_CANDIDATES` are measured on: neither
#: `TUNING_SEED` (the previous round chose the preset on those) nor the Monte Carlo's 0, and
#: no plant of the named-plant table in docs/paper.md R4.
RATE_TUNING_SEED = 1800
#: The normalised rates measured side by side with `tune_preset(6, candidates=RATE_CANDIDATES,
#: seed=RATE_TUNING_SEED)` (CLI: `neuroadaptive longrun --tune-preset --candidates rates`):
#: the preset's `error_normalized` (the norm of the whole zeta), the norm over the learning
#: outputs, and the rate per output, each at the preset's (gamma, epsilon) = (0.2, 0.1) and at
#: twice gamma (a larger bounded step, twice the rate at zero error).
RATE_CANDIDATES: Candidates = {
    f"{rule} eps 0.1, gamma {gamma:g}": ((rule,), {**FIRST_ROUNDS, "gamma": gamma,
                                                   "epsilon": 0.1})
    for rule, gamma in (("error_normalized", 0.2), ("learning_error_normalized", 0.2),
                        ("learning_error_normalized", 0.4), ("output_error_normalized", 0.2),
                        ("output_error_normalized", 0.4))
}


#: The seed of the plants the filter candidates of `FILTER_CANDIDATES` are measured on:
#: neither `TUNING_SEED`, `RATE_TUNING_SEED` nor the Monte Carlo's 0, and no plant of the
#: named-plant table in docs/paper.md R4.
FILTER_TUNING_SEED = 1818
#: The velocity filter's cutoff (section 4.1; docs/paper.md#d7-the-velocity-filter) under the
#: preset's rate, measured side by side with `tune_preset(6, candidates=FILTER_CANDIDATES,
#: seed=FILTER_TUNING_SEED, distributions=PLANT_UNCERTAIN)` (CLI: `neuroadaptive longrun
#: --tune-preset --candidates filters`): the formula's 12.5 Hz (the default), the text's
#: 25 Hz, and their midpoint. The cutoff is the controller's, not the plant's, so the plants
#: are drawn from `PLANT_UNCERTAIN` and each candidate is judged against the baseline with its
#: own filter.
FILTER_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 0.2, filter {hz:g} Hz": (
        ("error_normalized",), {**FIRST_ROUNDS, "filter_hz": hz, "gamma": 0.2, "epsilon": 0.1})
    for hz in (12.5, 18.75, 25.0)
}
#: kappa at the 25 Hz cutoff that `FILTER_CANDIDATES` chose (the better-damped loop changes
#: how much smoothing the learning needs), under the preset's rate, measured with
#: `tune_preset(6, 500, candidates=KAPPA_CANDIDATES, seed=FILTER_TUNING_SEED,
#: distributions=PLANT_UNCERTAIN, test="strict")` (CLI: `neuroadaptive longrun --tune-preset
#: --candidates kappa --test strict --preset-trials 500`): the plants of the filter round, 500
#: trials so that "lasts" sees a long run. Its choice is `paper.ROBUST`'s kappa.
KAPPA_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 0.2, filter 25 Hz, kappa {k:g}": (
        ("error_normalized",), {"filter_hz": 25.0, "epsilon": 0.1, "kappa": k, "gamma": 0.2,
                                "network_filter_hz": None, "link_error": None,
                                "mean_error": False, "rms_norm": False})
    for k in (2e-3, 5e-3, 1e-2, 2e-2)
}
#: The rounds after `KAPPA_CANDIDATES`: its choice, kappa = 1e-2, at the 25 Hz cutoff.
LATER_ROUNDS: dict[str, Any] = {"kappa": 1e-2, "filter_hz": 25.0, "epsilon": 0.1,
                                "network_filter_hz": None, "link_error": None,
                                "mean_error": False, "rms_norm": False}
#: The rate's three norms of `RATE_CANDIDATES` at gamma = 0.2, rechecked at the cutoff and
#: kappa that `KAPPA_CANDIDATES` chose, on the same plants, 500 trials, the strict test (CLI:
#: `neuroadaptive longrun --tune-preset --candidates preset-rates --test strict --preset-trials
#: 500`): whether the rate chosen at 12.5 Hz is still the one to keep at 25 Hz.
PRESET_RATE_CANDIDATES: Candidates = {
    f"{rule} eps 0.1, gamma 0.2, filter 25 Hz, kappa 0.01": (
        (rule,), {**LATER_ROUNDS, "gamma": 0.2})
    for rule in ("error_normalized", "output_error_normalized", "learning_error_normalized")
}
#: The preset's gamma rechecked at the cutoff and kappa that `KAPPA_CANDIDATES` chose (it was
#: chosen at 12.5 Hz and kappa = 2e-3, `CANDIDATES`), on the same plants, 500 trials, the
#: strict test (CLI: `neuroadaptive longrun --tune-preset --candidates preset-gamma --test
#: strict --preset-trials 500`): the preset's 0.2 and larger steps, since the runs that fail
#: the Monte Carlo learn too slowly.
PRESET_GAMMA_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma {g:g}, filter 25 Hz, kappa 0.01": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma": g})
    for g in (0.2, 0.3, 0.4, 0.6)
}
#: The step per update (the rounds above) against a step per second, `paper.robust_changes`'
#: `gamma_per_s` = 20 /s (0.2 at experiment 2's 100 Hz, 0.4 at experiment 4's 50 Hz): on the
#: plants of `PRESET_GAMMA_CANDIDATES`, experiment 2 learns only up to gamma = 0.2 and
#: experiment 4 lasts on all six from 0.3 up, so the step's limit scales with the update rate.
#: Its runs are configurations of `PRESET_GAMMA_CANDIDATES` (CLI: `--candidates preset-step
#: --test strict --preset-trials 500`); its choice is `paper.ROBUST`'s rate.
PRESET_STEP_CANDIDATES: Candidates = {
    "error_normalized eps 0.1, gamma 0.2 per update, filter 25 Hz, kappa 0.01": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma": 0.2}),
    "error_normalized eps 0.1, gamma 20 /s, filter 25 Hz, kappa 0.01": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0}),
}
#: epsilon under the step per second that `PRESET_STEP_CANDIDATES` chose (epsilon was chosen
#: with the first rate, at 0.2 per update, 12.5 Hz and kappa = 2e-3, `CANDIDATES`), on the same
#: plants, 500 trials, the strict test (CLI: `--candidates preset-epsilon --test strict
#: --preset-trials 500`). `error_normalized`'s rate gamma / (epsilon + ||zeta||) is largest,
#: gamma / epsilon, where the error is smallest, so epsilon sets the rate near convergence
#: (where measurement noise drives the weights) and gamma the bounded step far from it.
PRESET_EPSILON_CANDIDATES: Candidates = {
    f"error_normalized eps {e:g}, gamma 20 /s, filter 25 Hz, kappa 0.01": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "epsilon": e})
    for e in (0.1, 0.2, 0.4)
}
#: The projection's bound under today's preset: `paper.weight_bound`'s `bound_factor`, the
#: multiple of the torque limit the network's output may reach (2 since the projection was
#: built, never measured against another), on the same plants, 1000 trials (at 500 the preset
#: passes all 12 runs, and every Monte Carlo draw has weights at the bound), the strict test
#: (CLI: `--candidates preset-bound --test strict --preset-trials 1000`).
PRESET_BOUND_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 20 /s, filter 25 Hz, kappa 0.01, bound {b:g} u_max": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "bound_factor": b})
    for b in (2.0, 4.0, 8.0)
}
#: The velocity filter's cutoff rechecked under today's preset (it was chosen at 0.2 per update
#: and kappa = 2e-3, `FILTER_CANDIDATES`): the preset's 25 Hz and two lower cutoffs, which pass
#: less of the encoders' quantisation noise to the feedback and the network, on the same plants,
#: 500 trials, the strict test (CLI: `--candidates preset-filters --test strict --preset-trials
#: 500`).
PRESET_FILTER_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 20 /s, filter {hz:g} Hz, kappa 0.01": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "filter_hz": hz})
    for hz in (25.0, 21.875, 18.75)
}
#: The network's own velocity filter under today's preset (`paper.robust_changes`'
#: `network_filter_hz`; the fast loop keeps its 25 Hz): none (the preset: the network reads the
#: loop's filter) against 18.75 and 12.5 Hz. The network samples at 50-100 Hz, and the loop's
#: 25 Hz filter passes the encoders' quantisation noise up to and past the network's Nyquist
#: frequency into its inputs and its error; `PRESET_FILTER_CANDIDATES` showed that a lower
#: cutoff for the loop itself makes the loop unstable on these plants. The same plants, 500
#: trials, the strict test (CLI: `--candidates network-filters --test strict --preset-trials
#: 500`).
NETWORK_FILTER_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 20 /s, filter 25 Hz, kappa 0.01, network filter "
    f"{'none' if hz is None else f'{hz:g} Hz'}": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "network_filter_hz": hz})
    for hz in (None, 18.75, 12.5)
}
#: The error the torque outputs learn from under today's preset (`paper.robust_changes`'
#: `link_error`): eq. (36)'s z_3 alone (the preset) against z_3 + c z_1 for c on a decade
#: grid, 0.1, 0.3 and 1 (z_3 is in rad/s, z_1 in rad: c in 1/s). mu_1k, which would take the
#: link-side terms that enter through z_1, does not learn in the preset, and with z_3 alone
#: the network settles where phi_k z_3 averages to zero, not where the link error is
#: smallest (docs/paper.md#r4-the-long-run). The same plants, 500 trials, the strict test
#: (CLI: `--candidates link-error --test strict --preset-trials 500`).
LINK_ERROR_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 20 /s, filter 25 Hz, kappa 0.01, link error "
    f"{'none' if c is None else f'{c:g} z_1'}": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "link_error": c})
    for c in (None, 0.1, 0.3, 1.0)
}
#: What the update learns from under today's preset (`paper.robust_changes`' `mean_error`):
#: eq. (36)'s zeta_k at the sample (the preset) against the mean of the fast loop's zeta over
#: the period that ends at the sample, alone and with the network's own 18.75 Hz filter
#: (`NETWORK_FILTER_CANDIDATES`' choice). Both keep the encoders' noise that the loop's 25 Hz
#: filter passes above the network's Nyquist frequency out of what it learns; the mean costs
#: h / 2 of delay and no filter state. The same plants, 500 trials, the strict test (CLI:
#: `--candidates mean-error --test strict --preset-trials 500`).
MEAN_ERROR_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 20 /s, filter 25 Hz, kappa 0.01, "
    f"{'zeta_k' if not mean else 'mean zeta'}"
    f"{'' if hz is None else f', network filter {hz:g} Hz'}": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "mean_error": mean,
                                "network_filter_hz": hz})
    for mean, hz in ((False, None), (True, None), (True, 18.75))
}
#: The normalisation's floor epsilon under the period's mean error: the mean takes the noise
#: out of ||zeta||, so the error-normalised step gamma / (epsilon + ||zeta||) near
#: convergence grows toward gamma / epsilon (`MEAN_ERROR_CANDIDATES`: the mean alone learns
#: slowly and settles high on experiment 2, where a fixed rate learns as fast with the mean
#: as without it). Today's preset, then the mean at epsilon 0.1 (`MEAN_ERROR_CANDIDATES`' run),
#: 0.2 and 0.4. The same plants, 500 trials, the strict test (CLI: `--candidates
#: mean-epsilon --test strict --preset-trials 500`).
MEAN_EPSILON_CANDIDATES: Candidates = {
    f"error_normalized eps {eps:g}, gamma 20 /s, filter 25 Hz, kappa 0.01, "
    f"{'mean zeta' if mean else 'zeta_k'}": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "mean_error": mean,
                                "epsilon": eps})
    for mean, eps in ((False, 0.1), (True, 0.1), (True, 0.2), (True, 0.4))
}
#: The error-normalised rate's norm under the period's mean error: the period's RMS error,
#: sqrt(mean ||zeta||^2), keeps the noise power that ||zeta_k|| carries, so the step stays
#: where it was while the update learns along the mean (`MEAN_EPSILON_CANDIDATES`: a larger
#: floor mends experiment 2 but lets experiment 4 climb). Today's preset, the mean alone (both
#: as in `MEAN_ERROR_CANDIDATES`), the mean normalised by the RMS, and zeta_k normalised by
#: the RMS. The same plants, 500 trials, the strict test (CLI: `--candidates mean-rms --test
#: strict --preset-trials 500`).
MEAN_RMS_CANDIDATES: Candidates = {
    f"error_normalized eps 0.1, gamma 20 /s, filter 25 Hz, kappa 0.01, "
    f"{'mean zeta' if mean else 'zeta_k'}{', RMS norm' if rms else ''}": (
        ("error_normalized",), {**LATER_ROUNDS, "gamma_per_s": 20.0, "mean_error": mean,
                                "rms_norm": rms})
    for mean, rms in ((False, False), (True, False), (True, True), (False, True))
}
#: `MEAN_RMS_CANDIDATES`' near tie: the preset and the mean with the RMS norm pass all 12 runs
#: and their medians differ by 1 % (0.0316 / 0.0319), less than a change of the CMAC's hash
#: seed moves a run. The two, rerun on the same plants at the Monte Carlo's 1000 trials, where
#: the strict test sees the slow climbs that 500 trials cannot (CLI: `--candidates
#: mean-rms-tie --test strict --preset-trials 1000`). Not run to its end: the challenger's
#: Monte Carlo, run first, passed 18 of 20, so no result of it could change the preset.
MEAN_RMS_TIE_CANDIDATES: Candidates = {
    k: MEAN_RMS_CANDIDATES[k] for k in list(MEAN_RMS_CANDIDATES)[::2]}
#: `sweep.UNCERTAIN` without the velocity filter's cutoff: the plants alone (the filter is a
#: choice of the controller, which `FILTER_CANDIDATES` makes).
PLANT_UNCERTAIN: dict[str, tuple[str, float, float]] = {
    k: v for k, v in UNCERTAIN.items() if k != "filter_omega_f"}
#: Every `tune_preset` round by its CLI name (`neuroadaptive longrun --tune-preset --candidates
#: NAME`): (candidates, the seed of its plants, their distributions; None: `sweep.UNCERTAIN`).
CANDIDATE_SETS: dict[str, tuple[Candidates, int, dict[str, tuple[str, float, float]] | None]] = {
    "preset": (CANDIDATES, TUNING_SEED, None),
    "rates": (RATE_CANDIDATES, RATE_TUNING_SEED, None),
    "filters": (FILTER_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "kappa": (KAPPA_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "preset-rates": (PRESET_RATE_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "preset-gamma": (PRESET_GAMMA_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "preset-step": (PRESET_STEP_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "preset-epsilon": (PRESET_EPSILON_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "preset-bound": (PRESET_BOUND_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "preset-filters": (PRESET_FILTER_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "network-filters": (NETWORK_FILTER_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "link-error": (LINK_ERROR_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "mean-error": (MEAN_ERROR_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "mean-epsilon": (MEAN_EPSILON_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "mean-rms": (MEAN_RMS_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
    "mean-rms-tie": (MEAN_RMS_TIE_CANDIDATES, FILTER_TUNING_SEED, PLANT_UNCERTAIN),
}
#: The fields of a `tune_preset` candidate that change the loop without the network too: a
#: candidate whose config differs from the experiment's in one is judged against the baseline
#: with it.
LOOP_FIELDS = ("filter_omega_f", "filter_zeta", "lambda_", "g1", "g2", "g3")


def loop_changes(cfg: ExperimentConfig, plain: ExperimentConfig) -> dict[str, Any]:
    """The `LOOP_FIELDS` in which `cfg` differs from `plain`, with `cfg`'s values: what
    `plain.replace(**...)` needs for the loop without the network that `cfg` runs beside."""
    return {k: getattr(cfg, k) for k in LOOP_FIELDS if getattr(cfg, k) != getattr(plain, k)}


def trials_to(rms_deg: Sequence[float], level: float) -> int | None:
    """The 1-based first trial whose RMS is at most `level` (None: never)."""
    return next((k + 1 for k, v in enumerate(rms_deg) if v <= level), None)


def candidate_config(n: int, modifications: Sequence[str],
                     changes: dict[str, Any]) -> ExperimentConfig:
    """Experiment `n` in the `robust` variant with a `tune_preset` candidate: output smoothing,
    the projection bound, plus `modifications`, and `changes`, keywords of
    `paper.robust_changes` (absent: `paper.ROBUST`'s; a `gamma` is the delta rule's step per
    update, gamma / h for an integrated rule)."""
    return paper.variant(paper.experiment(n), "robust", modifications=tuple(modifications),
                         **changes)


def _check_test(test: str) -> None:
    if test not in TUNE_TESTS:
        raise ValueError(f"test: must be one of {', '.join(map(repr, TUNE_TESTS))}, "
                         f"got {test!r}")


def tune_preset(draws: int = 6, trials: int = LEARNS["trials"], *,
                experiments: Sequence[int] = EXPERIMENTS, seed: int = TUNING_SEED,
                candidates: Candidates | None = None,
                distributions: Mapping[str, tuple[str, float, float]] | None = None,
                executor: Executor | Any | None = None,
                out: str | os.PathLike[str] | None = None,
                progress: bool = False, test: str = "learns") -> dict[str, Any]:
    """The procedure behind `paper.ROBUST`'s rate, filter cutoff and kappa: every candidate
    (`CANDIDATES`, `RATE_CANDIDATES`, `FILTER_CANDIDATES`, `KAPPA_CANDIDATES`) on `draws`
    plants drawn from `sweep.UNCERTAIN` with `seed` (never the Monte Carlo's), for each
    experiment, `trials` trials, beside each plant's baseline. Selection: the candidate whose
    runs pass `test` on the most (plant, experiment) pairs, without a divergence; ties go to the
    lower median of the last trial's RMS over the baseline. `test` is "learns" (`LEARNS`: at
    most 0.25 x the baseline within the trials; the rule of the round that chose the rate) or
    "strict" (`draw_verdict`'s `passes`: it learns within `LEARNS`' trials and lasts over all
    `trials`, so a run that touches a quarter and climbs back does not count; the rule of the
    filter and kappa rounds). A candidate whose config differs from the experiment's in a
    `LOOP_FIELDS` field is judged against the baseline with it. `distributions` replaces
    `sweep.UNCERTAIN` (None: it). Returns every run's numbers, each candidate's counts of both
    tests and the choice (its label)."""
    _check_test(test)  # before any work
    candidates = CANDIDATES if candidates is None else candidates
    resources: list[Any] = []
    if executor is None:
        executor, resources = _default_executor(None)
    rows: list[dict[str, Any]] = []
    folder = Path(out) if out else None
    try:
        for n in experiments:
            plain = paper.experiment(n).replace(network=False, name="baseline")

            def baselines(cfg: ExperimentConfig, name: str) -> dict[int, Any]:
                """Each draw's baseline RMS (3 trials of `cfg`, rows in `name`.csv), by sample."""
                ref = sweep(cfg, trials=3, samples=draws, seed=seed, executor=executor,
                            distributions=distributions, progress=progress,
                            out=folder / f"{name}.csv" if folder else None)
                return {r["sample"]: r.get("final_rms_deg") for r in ref.records()}

            # One baseline per loop: candidates that share one (the later rounds' 25 Hz) share
            # its baselines, named after the first candidate with it.
            loops = {(): baselines(plain, f"preset-exp{n}-baseline")}
            for i, (label, (mods, ch)) in enumerate(candidates.items()):
                cfg = candidate_config(n, mods, ch)
                loop = loop_changes(cfg, plain)
                key = tuple(loop.items())
                if key not in loops:
                    loops[key] = baselines(plain.replace(**loop), f"preset-exp{n}-baseline-{i}")
                base = loops[key]
                table = sweep(cfg, trials=trials, samples=draws, seed=seed, executor=executor,
                              distributions=distributions, curves=True, progress=progress,
                              out=folder / f"preset-exp{n}-{i}.csv" if folder else None)
                for r in table.records():
                    b = base.get(r["sample"])
                    curve = r.get("rms_curve") or []
                    v = draw_verdict(cfg, r, b)
                    rows.append({"experiment": n, "candidate": label, "sample": r["sample"],
                                 "baseline_rms_deg": b, "to_quarter": v["to_quarter"],
                                 "last_over_baseline": curve[-1] / b if curve and b else None,
                                 "best_rms_deg": r.get("best_rms_deg"),
                                 "final_over_best": v["final_over_best"], "trend": v["trend"],
                                 "learns": v["to_quarter"] is not None,
                                 "passes": v["passes"],
                                 "diverged": v["diverged"]})
    finally:
        _close(resources, cancel=False)
    scores, choice = preset_choice(rows, list(candidates), test)
    return {"draws": draws, "trials": trials, "seed": seed, "test": test,
            "experiments": list(experiments),
            "candidates": {k: {"modifications": list(m), **c}
                           for k, (m, c) in candidates.items()},
            "scores": scores, "rows": rows, "choice": choice}


def preset_choice(rows: list[dict[str, Any]], labels: Sequence[str],
                  test: str = "learns") -> tuple[list[dict[str, Any]], str]:
    """`tune_preset`'s selection from its rows: per candidate label, the runs that learn, that
    pass (learn and last), that diverged, and the median last trial over the baseline; the
    choice is the candidate without a divergence (if any has none) with the most runs passing
    `test`, ties to the lower median."""
    _check_test(test)
    scores = []
    for label in labels:
        mine = [r for r in rows if r["candidate"] == label]
        ratios = [r["last_over_baseline"] for r in mine if r["last_over_baseline"] is not None]
        median = float(np.median(ratios)) if ratios else math.inf
        scores.append({"candidate": label, "learns": sum(r["learns"] for r in mine),
                       "passes": sum(r["passes"] for r in mine), "runs": len(mine),
                       "diverged": sum(r["diverged"] for r in mine),
                       "median_last_over_baseline": median})
    ok = [s for s in scores if s["diverged"] == 0] or scores
    count = "learns" if test == "learns" else "passes"
    choice = min(ok, key=lambda s: (-s[count], s["median_last_over_baseline"]))
    return scores, choice["candidate"]


#: The long rows (thousands of trials) checkpoint this often, so a killed study resumes
#: inside the row it was running (`sweep(..., checkpoint_every=)`).
ROW_CHECKPOINT_EVERY = 100


def lasts(row: dict[str, Any]) -> bool:
    """Whether a sweep row learned something that lasts (`LASTS`)."""
    if row.get("error") or row.get("diverged") or row.get("final_over_best") is None:
        return False
    return all(row.get(k) is not None and row[k] <= v for k, v in LASTS.items())


#: The fields the study's runs set (on top of the `learning` variant).
_STUDY_FIELDS = ("robust", "nu", "deadzone", "w_max", "smoothing", "gamma", "epsilon",
                 "ideal_velocities")


def study_points(n: int) -> list[tuple[str, dict[str, Any]]]:
    """The runs of the study on experiment `n`: (label, changes to the `learning` variant)."""
    robust = paper.variant(paper.experiment(n), "robust")
    rows: list[tuple[str, dict[str, Any]]] = [
        (f"sigma nu={nu:g}", {"robust": "sigma", "nu": nu}) for nu in SIGMA_NU]
    rows += [(name, dict(ch)) for name, ch in SIMPLE.items()]
    rows.append(("robust", {f: getattr(robust, f) for f in _STUDY_FIELDS[:-1]}))
    rows.append(("ideal sensors (sigma nu=0.001)", {"ideal_velocities": True}))
    return rows


def _points(rows: Sequence[tuple[str, dict[str, Any]]],
            base: ExperimentConfig) -> list[dict[str, Any]]:
    """Sweep points with every swept field named in each (so rows are told apart), the fields a
    run leaves alone at `base`'s values."""
    values = base.to_dict(full=True)
    return [{f: ch.get(f, values[f]) for f in _STUDY_FIELDS} for _, ch in rows]


def tune(trials: int = 1000, *, experiments: Sequence[int] = EXPERIMENTS,
         executor: Executor | Any | None = None, out: str | os.PathLike[str] | None = None,
         progress: bool = False) -> dict[str, Any]:
    """The procedure behind `paper.ROBUST`: runs the `robust` variant of each experiment over
    `TUNING_GRID` (kappa x nu), `trials` trials each, on the calibrated plant. Selection: among
    the points whose runs on every experiment last (`lasts`: no divergence, final within 1.5 x
    best, no upward trend, bounded weight growth), the lowest mean over the experiments of the
    final RMS; a tie goes to the larger kappa (more smoothing). Returns the grid's rows and the
    choice (`kappa`, `nu`), or `None` if no point lasts."""
    resources: list[Any] = []
    if executor is None:
        executor, resources = _default_executor(None)
    rows: list[dict[str, Any]] = []
    try:
        for n in experiments:
            inv_h2 = paper.experiment(n).frequency_hz ** 2
            grid = [(k, nu) for k in TUNING_GRID["kappa"] for nu in TUNING_GRID["nu"]]
            points = [{"robust": "output_smoothing", "nu": nu, "smoothing": k * inv_h2}
                      for k, nu in grid]
            base = paper.variant(paper.experiment(n), "robust")
            table = sweep(base, points=points, trials=trials, executor=executor,
                          out=Path(out) / f"tune-exp{n}.csv" if out else None,
                          progress=progress)
            for (k, nu), r in zip(grid, table, strict=True):
                rows.append({"experiment": n, "kappa": k, "nu": nu, **r})
    finally:
        _close(resources, cancel=False)
    scored = []
    for k in TUNING_GRID["kappa"]:
        for nu in TUNING_GRID["nu"]:
            mine = [r for r in rows if r["kappa"] == k and r["nu"] == nu]
            if len(mine) == len(experiments) and all(lasts(r) for r in mine):
                finals = [r["final_over_best"] * r["best_rms_deg"] for r in mine]
                scored.append((float(np.mean(finals)), -k, nu))
    choice = None
    if scored:
        _, neg_k, nu = min(scored)
        choice = {"kappa": -neg_k, "nu": nu}
    return {"trials": trials, "experiments": list(experiments), "grid": TUNING_GRID,
            "rows": [{k: v for k, v in r.items() if k not in ("rms_curve", "weight_curve")}
                     for r in rows], "choice": choice}


#: What is known about each modification's boundedness (and where this project computes it).
BOUNDEDNESS = {
    "sigma": "Uniformly ultimately bounded (Ioannou and Kokotovic, 1984); the paper's "
             "analysis (eqs. 41-50, Table 3) computes the bound for the delta rule: "
             "`neuroadaptive table3` and `neuroadaptive.stability`.",
    "e_mod": "Uniformly ultimately bounded for the continuous-time law (Narendra and "
             "Annaswamy, 1987); the leakage vanishes with the error, so the weights are not "
             "held once the error is small, the regime where noise drives drift (Macnab 2019 "
             "reports drift in practice). The paper's discrete-time bound does not apply "
             "directly (its leakage is not constant); not computed here.",
    "deadzone": "Bounded when the threshold exceeds the error that the disturbance alone "
                "causes (Peterson and Narendra, 1982); that bound needs the disturbance size, "
                "unknown here, so none is computed; below the threshold the weights are "
                "frozen, above it the sigma bound applies.",
    "projection": "Bounded by construction: |w| <= w_max always, for every rule and "
                  "composition (tested), so the output is at most m c w_max; with the "
                  "network as a bounded input to the paper's error system (eqs. 32-45) the "
                  "tracking error is uniformly ultimately bounded whenever the feedback alone "
                  "is (docs/paper.md R5: the theorem the robust preset rests on).",
    "smoothing": "Macnab (2019) proves uniform ultimate boundedness of the n-input smoothed "
                 "CMAC with leakage; with nu > 0 the sigma bound applies to the common mode "
                 "(rust/learn/smoothing.rs gives the argument); not computed separately.",
    "output_smoothing": "The smoothing term is gradient descent on a positive semi-definite "
                        "quadratic (the output change between samples), so it only adds a "
                        "non-positive term to the weight Lyapunov derivative; with nu > 0 "
                        "the sigma bound of eqs. (41)-(50) holds with that term dropped "
                        "(conservative). No bound specific to it is computed.",
    "normalized": "A rate in (0, gamma / epsilon]: every bound of the same law at a constant "
                  "rate of at most gamma / epsilon holds.",
    "error_normalized": "A rate in (0, gamma / epsilon]: as `normalized`; the error term's "
                        "step is at most gamma ||phi||, whatever the error scale.",
    "credit": "Each cell's rate is at most m gamma: every bound of the law at that rate "
              "holds.",
    "learning_error_normalized": "A rate in (0, gamma / epsilon]: as `error_normalized`, "
                                 "the norm taken over the outputs that learn.",
    "output_error_normalized": "Each output's rate in (0, gamma / epsilon] (a diagonal rate "
                               "matrix) and each output's error term steps at most "
                               "gamma ||phi|| whatever its error; no bound of its own is "
                               "claimed (a rate varying per output and sample is not the "
                               "constant-rate argument): with projection, bounded by "
                               "construction.",
}


def _verdict(row: dict[str, Any]) -> str:
    if row.get("error"):
        return f"failed ({row['error']})"
    if row.get("diverged"):
        return "diverged"
    if lasts(row):
        return "learns and lasts"
    parts = []
    if (row.get("final_over_best") or 0) > LASTS["final_over_best"]:
        parts.append(f"drifts back (final {row['final_over_best']:.2f} x best)")
    if (row.get("trend") or 0) > LASTS["trend"]:
        parts.append(f"still rising (trend {row['trend']:.2f})")
    if (row.get("weight_growth") or 0) > LASTS["weight_growth"]:
        parts.append(f"weights grow ({row['weight_growth']:.2f} x over the second half)")
    return "; ".join(parts) or "does not last"


def _final(row: dict[str, Any]) -> float | None:
    if row.get("final_over_best") is None or row.get("best_rms_deg") is None:
        return None
    return float(row["final_over_best"] * row["best_rms_deg"])


def _figures(study: dict[int, list[tuple[str, dict[str, Any]]]], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    for metric, ylabel, fname in (("rms_curve", "RMS error (deg)", "longrun-rms.png"),
                                  ("weight_curve", "max |w|", "longrun-weights.png")):
        fig, axes = plt.subplots(1, len(study), figsize=(6.5 * len(study), 4.2), squeeze=False)
        for ax, (n, runs) in zip(axes[0], study.items(), strict=True):
            for label, row in runs:
                y = row.get(metric) or []
                if y:
                    style = "-" if label.startswith(("robust", "ideal")) else "--"
                    ax.plot(np.arange(1, len(y) + 1), y, style, lw=1.1, label=label)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("trial")
            ax.set_ylabel(ylabel)
            ax.set_title(f"experiment {n} ({paper.experiment(n).frequency_hz:g} Hz, "
                         f"m = {paper.experiment(n).layers})")
            ax.grid(alpha=0.3, which="both")
        axes[0][-1].legend(fontsize=7, loc="best")
        fig.tight_layout()
        fig.savefig(out / fname, dpi=110)
        plt.close(fig)
        names.append(fname)
    return names


def _mc_figure(mc: list[dict[str, Any]], out: Path) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    xs = [r["final_over_baseline"] for r in mc if r.get("final_over_baseline") is not None]
    ys = [r["final_over_best"] for r in mc if r.get("final_over_baseline") is not None]
    ok = [r["passes"] for r in mc if r.get("final_over_baseline") is not None]
    ax.scatter(xs, ys, c=["tab:green" if o else "tab:red" for o in ok], s=25)
    ax.axvline(LEARNS["fraction"], ls=":", c="k", lw=0.8)
    ax.axhline(LASTS["final_over_best"], ls=":", c="k", lw=0.8)
    ax.set_xlabel("final RMS / the draw's baseline RMS (no network)")
    ax.set_ylabel("final RMS / the run's best RMS")
    ax.set_title("Monte Carlo of the robust variant (green: passes)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "longrun-montecarlo.png", dpi=110)
    plt.close(fig)
    return "longrun-montecarlo.png"


def in_bound(cfg: ExperimentConfig, weight_curve: Sequence[float]) -> bool | None:
    """Whether max |w| stayed inside the projection bound of `cfg` on every trial (None: `cfg`
    has no projection)."""
    if "projection" not in cfg.robust_names:
        return None
    return bool(weight_curve) and max(weight_curve) <= cfg.w_max


def draw_verdict(cfg: ExperimentConfig, row: dict[str, Any],
                 baseline: float | None) -> dict[str, Any]:
    """One Monte Carlo draw's numbers from its sweep row (with curves) and its baseline RMS:
    trials to half and a quarter of the baseline, best, final, trend, max |w|; whether it
    *learns* (`LEARNS`), *lasts* (final within 1.5 x best, last tenth within 10 % of the middle
    tenth, weights inside the bound, or growing at most 1.25 x without one; `LASTS`) and
    `passes`, both (the strict test)."""
    curve = row.get("rms_curve") or []
    weights = row.get("weight_curve") or []
    final = _final(row)
    bounded = in_bound(cfg, weights)
    out = {"baseline_rms_deg": baseline,
           "to_half": trials_to(curve, 0.5 * baseline) if baseline else None,
           "to_quarter": trials_to(curve, LEARNS["fraction"] * baseline) if baseline else None,
           "best_rms_deg": row.get("best_rms_deg"), "best_trial": row.get("best_trial"),
           "final_rms_deg": final, "final_over_best": row.get("final_over_best"),
           "trend": row.get("trend"), "weight_growth": row.get("weight_growth"),
           "max_weight": max(weights) if weights else None, "in_bound": bounded,
           "diverged": bool(row.get("diverged") or row.get("error"))}
    out["final_over_baseline"] = final / baseline if final is not None and baseline else None
    out["learns"] = bool(out["to_quarter"] is not None and out["to_quarter"] <= LEARNS["trials"])
    weights_ok = bounded if bounded is not None else (
        (row.get("weight_growth") or math.inf) <= LASTS["weight_growth"])
    out["lasts"] = bool(
        not out["diverged"] and weights_ok
        and (row.get("final_over_best") or math.inf) <= LASTS["final_over_best"]
        and (row.get("trend") or math.inf) <= LASTS["trend"])
    out["passes"] = out["learns"] and out["lasts"]
    return out


def montecarlo(draws: int = 20, trials: int = 1000, *, experiment: int = 4, seed: int = 0,
               distributions: Mapping[str, tuple[str, float, float]] | None = None,
               executor: Executor | Any | None = None, out: str | os.PathLike[str] | None = None,
               progress: bool = False) -> list[dict[str, Any]]:
    """The `robust` variant of `experiment` on `draws` plants drawn from `distributions`
    (None: `PLANT_UNCERTAIN`, the plants of `sweep.UNCERTAIN`, per joint: rotor friction,
    static friction and torque gain; payload, stiffness; the variant keeps its own filter
    cutoff; `sweep.UNCERTAIN` draws the cutoff too), seeded, `trials` trials each, beside the
    baseline (backstepping without the network, 3 trials, the variant's filter) on the same
    draws. Per draw (`draw_verdict`): the drawn values, the baseline, the trials to half and a
    quarter of it, best, final, trend, max |w| and whether it learns, lasts and passes (both);
    draws whose baseline diverges are marked."""
    distributions = PLANT_UNCERTAIN if distributions is None else distributions
    robust = paper.variant(paper.experiment(experiment), "robust")
    base = robust.replace(network=False, name="baseline")
    folder = Path(out) if out else None
    net = sweep(robust, trials=trials, samples=draws, seed=seed, executor=executor,
                distributions=distributions, curves=True, progress=progress,
                out=folder / "montecarlo.csv" if folder else None)
    ref = sweep(base, trials=3, samples=draws, seed=seed, executor=executor,
                distributions=distributions, progress=progress,
                out=folder / "montecarlo-baseline.csv" if folder else None)
    rows = []
    for r, b in zip(net, ref, strict=True):
        drawn = {k: r[k] for k in net.drawn}
        baseline = None if b.get("diverged") or b.get("error") else b.get("final_rms_deg")
        rows.append({"sample": r["sample"], **drawn, **draw_verdict(robust, r, baseline),
                     "baseline_diverged": bool(b.get("diverged"))})
    return rows


def longrun(out: str | os.PathLike[str], trials: int = 2000, *, draws: int = 20,
            mc_trials: int = 1000, seed: int = 0, experiments: Sequence[int] = EXPERIMENTS,
            executor: Executor | Any | None = None, progress: bool = False) -> dict[str, Any]:
    """Runs the long-run study (module docstring) into `out` and returns its `longrun.json`
    content. One executor (a local Dask cluster unless given) serves every sweep."""
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    resources: list[Any] = []
    if executor is None:
        executor, resources = _default_executor(None)
    study: dict[int, list[tuple[str, dict[str, Any]]]] = {}
    try:
        for n in experiments:
            runs = study_points(n)
            base = paper.variant(paper.experiment(n), "learning")
            # The points are distinct, so the table's rows follow them one for one.
            table = sweep(base, points=_points(runs, base), trials=trials, executor=executor,
                          out=folder / f"exp{n}.csv", progress=progress, curves=True,
                          checkpoint_every=ROW_CHECKPOINT_EVERY)
            study[n] = [(label, row) for (label, _), row in zip(runs, table, strict=True)]
        mc = montecarlo(draws, mc_trials, seed=seed, executor=executor, out=folder,
                        progress=progress) if draws else []
    finally:
        _close(resources, cancel=False)
    figures = _figures(study, folder)
    if mc:
        figures.append(_mc_figure(mc, folder))
    keep = _STUDY_FIELDS
    data: dict[str, Any] = {
        "version": _core.__version__, "trials": trials, "seed": seed, "mc_trials": mc_trials,
        "draws": draws, "lasts": LASTS, "robust_parameters": paper.ROBUST,
        "machine": platform.processor() or platform.machine(),
        "wall_s": time.perf_counter() - t0, "figures": figures,
        "experiments": {str(n): [{
            "label": label, **{k: row[k] for k in keep}, "best_rms_deg": row["best_rms_deg"],
            "best_trial": row["best_trial"], "final_rms_deg": _final(row),
            "final_over_best": row["final_over_best"], "trend": row["trend"],
            "weight_growth": row["weight_growth"], "max_weight_end":
            (row.get("weight_curve") or [None])[-1], "diverged": row["diverged"],
            "verdict": _verdict(row), "rms_deg": row.get("rms_curve"),
            "max_weight": row.get("weight_curve")} for label, row in runs]
            for n, runs in study.items()},
        "montecarlo": mc, "boundedness": BOUNDEDNESS,
        "config": {str(n): paper.variant(paper.experiment(n), "robust").to_dict()
                   for n in experiments},
    }
    (folder / "longrun.json").write_text(json.dumps(data, indent=1))
    (folder / "longrun.md").write_text(markdown(data))
    return data


def _fmt(v: Any, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}f}" if isinstance(v, float) else str(v)


def markdown(data: dict[str, Any]) -> str:
    """The long-run report from `longrun.json`'s content."""
    lines = [
        "# The long run: does the learning last?", "",
        f"{data['trials']} trials per run, calibrated plant, encoders and velocity filter on, "
        f"only u_k learning (the `learning` variant unless the run says otherwise); "
        f"neuroadaptive {data['version']}, {data['wall_s']:.0f} s on this machine. A run "
        f"*lasts* when its final RMS (mean of the last 10 trials) is within "
        f"{LASTS['final_over_best']} x its best, the mean of its last tenth of trials is "
        f"within {100 * (LASTS['trend'] - 1):.0f} % of its middle tenth, and max |w| grows by "
        f"at most {LASTS['weight_growth']} x over the second half. Background: "
        "[docs/paper.md](../docs/paper.md#robust-weight-updates).", "",
        "![RMS per trial](longrun-rms.png)", "", "![max |w| per trial](longrun-weights.png)", ""]
    for n, runs in data["experiments"].items():
        cfg = paper.experiment(int(n))
        lines += [f"## Experiment {n} ({cfg.frequency_hz:g} Hz, {cfg.update}, m = {cfg.layers})",
                  "", "| run | best RMS (trial) | final RMS | final / best | trend | "
                  "max abs w end | weight growth | verdict |", "|---|---|---|---|---|---|---|---|"]
        for r in runs:
            lines.append(f"| {r['label']} | {_fmt(r['best_rms_deg'])} ({r['best_trial']}) | "
                         f"{_fmt(r['final_rms_deg'])} | {_fmt(r['final_over_best'], 2)} | "
                         f"{_fmt(r['trend'], 2)} | {_fmt(r['max_weight_end'])} | "
                         f"{_fmt(r['weight_growth'], 2)} | {r['verdict']} |")
        lines.append("")
    mc = data["montecarlo"]
    if mc:
        counted = [r for r in mc if not r["baseline_diverged"]]
        apart = [r for r in mc if r["baseline_diverged"]]
        ok = sum(r["passes"] for r in counted)
        lines += ["## Across plants: Monte Carlo of the robust variant", "",
                  f"{len(mc)} draws of `longrun.PLANT_UNCERTAIN` (per joint: rotor viscous "
                  f"and Coulomb friction, static friction, torque gain; payload, stiffness; "
                  f"the variant's own filter cutoff; seed {data['seed']}), experiment 4, "
                  f"{data['mc_trials']} trials "
                  f"each. A draw *learns* when it reaches at most {LEARNS['fraction']} x its "
                  f"own baseline (backstepping without the network on the same plant) within "
                  f"{LEARNS['trials']} trials; it *lasts* when it ends within "
                  f"{LASTS['final_over_best']} x its best, its last tenth of trials within "
                  f"{100 * (LASTS['trend'] - 1):.0f} % of the middle tenth and its weights "
                  f"inside the projection bound; it passes when both hold.", "",
                  f"- passes (learns and lasts): **{ok} of {len(counted)}** draws",
                  f"- learns: {sum(r['learns'] for r in counted)} of {len(counted)}; lasts: "
                  f"{sum(r['lasts'] for r in counted)} of {len(counted)}",
                  f"- draws on which the baseline itself diverges (counted apart): {len(apart)}"
                  + (f"; the network diverged on {sum(r['diverged'] for r in apart)} of them"
                     if apart else ""), "",
                  "![Monte Carlo](longrun-montecarlo.png)", "",
                  "| draw | baseline | to half | to quarter | best | final | final / baseline "
                  "| final / best | trend | max abs w | learns | lasts |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in mc:
            baseline = "diverged" if r["baseline_diverged"] else _fmt(r["baseline_rms_deg"])
            lines.append(f"| {r['sample']} | {baseline} | {_fmt(r['to_half'])} | "
                         f"{_fmt(r['to_quarter'])} | {_fmt(r['best_rms_deg'])} | "
                         f"{_fmt(r['final_rms_deg'])} | {_fmt(r['final_over_baseline'], 2)} | "
                         f"{_fmt(r['final_over_best'], 2)} | {_fmt(r['trend'], 2)} | "
                         f"{_fmt(r['max_weight'])} | {'yes' if r['learns'] else 'no'} | "
                         f"{'yes' if r['lasts'] else 'no'} |")
        lines.append("")
    lines += ["## What is known about boundedness", ""]
    lines += [f"- **{k}**: {v}" for k, v in data["boundedness"].items()]
    lines += ["", "## Reproduce", "", f"    neuroadaptive longrun --out DIR --trials "
              f"{data['trials']} --draws {data['draws']} --seed {data['seed']}", ""]
    return "\n".join(lines)
