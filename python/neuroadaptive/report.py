"""`neuroadaptive reproduce`: every analysis and experiment of the paper, side by side with ours.

Writes `DIR/report.md`, `DIR/results.json` and the figures `DIR/*.png`. First the plants
(`REPORT_PLANTS`: the default plant and the first calibration) are held against every
measurement the paper reports of the robot without the network (`neuroadaptive.identification`);
then every network experiment of Table 5 and the 25 Hz runs run on each plant in every variant
(`neuroadaptive.paper.VARIANTS`: `as_stated`, section 4.4's constants exactly; `learning`, the
smallest changes that let the network learn; `robust`, the recommended configuration), each
change with its reason. Results fall where they fall; the claims matrix says which of the
paper's claims each plant and variant reproduces and which not.
"""

from __future__ import annotations

import json
import math
import os
import platform
import re
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from neuroadaptive import (
    _progress,
    _tables,
    faults,
    identification,
    paper,
    plots,
    stability,
)
from neuroadaptive.experiment import (
    ExperimentConfig,
    Result,
    _collect,
    run,
    run_many,
    trials_to_converge,
)
from neuroadaptive.sweep import SweepTable, grid_configs, sweep, tradeoff_figure

#: The trade-off sweep of the report: network rate x layers on experiment 4, learning variant.
TRADEOFF_GRID = {"frequency_hz": (25.0, 50.0, 100.0, 200.0), "layers": (100, 200, 400, 800)}
#: Trials of the long-run summary: experiment 4 in every named variant (paper.VARIANTS).
LONG_TRIALS = 1000
CONVERGENCE = ("trials to converge: the first trial from which the RMS stays within 5 % of the "
               "last trial's RMS through the end, for at least 10 trials (None otherwise)")

#: The variants of every network experiment.
VARIANTS = paper.VARIANTS
#: The plants every network experiment runs on: the default plant first (its results fill the
#: figures, the trade-off and the long-run summary), then the first calibration.
REPORT_PLANTS = tuple(dict.fromkeys((paper.DEFAULT_PLANT_NAME, "calibrated")))
Change = paper.Change


def variant(cfg: ExperimentConfig, name: str) -> tuple[ExperimentConfig, tuple[Change, ...]]:
    """`cfg` in variant `name` (`neuroadaptive.paper.variant`) and the changes applied."""
    return paper.variant(cfg, name), paper.variant_changes(cfg, name)


@dataclass
class Run:
    """One experiment run of the report."""

    key: str
    experiment: int | None
    variant: str
    config: ExperimentConfig
    changes: tuple[Change, ...]
    group: str = "table5"  # "table5", "hz25", "gamma" or "readings" (of the network)
    result: Result | None = None
    plant: str = paper.DEFAULT_PLANT_NAME


def _check_out(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise OSError(f"cannot write to the output folder {out}: {e.strerror or e}") from None


def _parse_experiments(experiments: Sequence[int] | None) -> list[int]:
    known = [row["id"] for row in _tables.TABLE5]
    chosen = list(experiments) if experiments else known
    bad = [e for e in chosen if e not in known]
    if bad:
        raise ValueError(f"experiments: unknown experiment {bad[0]!r}; the paper's Table 5 has "
                         f"{', '.join(map(str, known))}")
    return chosen


def plan(trials: int, experiments: Sequence[int] | None = None,
         plants: Sequence[str] | None = None) -> list[Run]:
    """The network runs of the report, on each of `plants` (default `REPORT_PLANTS`): Table 5's
    experiments and 25 Hz in every variant; on the first plant also the reading of "the same
    gamma" and the readings of the network (which outputs learn, the norm of phi)."""
    plants = tuple(plants or REPORT_PLANTS)
    chosen = _parse_experiments(experiments)
    runs = []
    for plant in plants:
        tag = "" if plant == plants[0] else f"{plant}:"
        for n in chosen:
            for v in VARIANTS:
                cfg, ch = variant(paper.experiment(n, plant=plant), v)
                runs.append(Run(f"{tag}exp{n}-{v}", n, v, cfg, ch, plant=plant))
        # Section 4.5: "at 25 Hz both methods fail". Layers: the paper doubles m when it halves
        # the rate, so 25 Hz gets twice the 50 Hz sizes (Table 5 rows 3, 4).
        for update, layers in (("delta", 800), (paper.INTEGRATED_RULE, 600)):
            base = paper.experiment(4, plant=plant).replace(
                frequency_hz=25.0, update=update, layers=layers, name=f"25 Hz {update}")
            for v in VARIANTS:
                cfg, ch = variant(base, v)
                runs.append(Run(f"{tag}25hz-{update}-{v}", None, v, cfg, ch, group="hz25",
                                plant=plant))
    # docs/paper.md#d14-the-integrated-update-and-the-same-gamma: does "the same gamma" (section
    # 4.5) mean the same constant in eq. (12) (gamma = 0.2, so h gamma per update) or the same step
    # per update (gamma / h)? Experiment 1's learning variant uses gamma / h; this run keeps gamma =
    # 0.2.
    if 1 in chosen:
        cfg, ch = variant(paper.experiment(1, plant=plants[0]), "learning")
        ch = tuple(c for c in ch if c.field != "gamma")
        cfg = cfg.replace(gamma=paper.CONTROLLER["gamma"],
                          name="experiment 1 (learning, gamma = 0.2 in eq. 12)")
        runs.append(Run("exp1-learning-same-gamma", 1, "learning", cfg, ch, group="gamma",
                        plant=plants[0]))
    # The network's readings (docs/paper.md#d3-weight-update-scaling,
    # docs/paper.md#d4-bursting-and-which-outputs-learn): "||phi|| <= 0.1" as 0.1 per active
    # cell rather than over the m cells, in the stated constants; and all six outputs learning
    # in the learning variant (which lets only u_k learn).
    n = 4 if 4 in chosen else chosen[-1]
    for key, v, change, why in (
            ("norm-per-cell", "as_stated", {"norm_reading": "per_cell"},
             "||phi|| <= 0.1 read as 0.1 per active cell"),
            ("all-outputs-learn", "learning", {"learn": (True,) * 6},
             "all six outputs learn (mu_1k, mu_2k, u_k)")):
        cfg, ch = variant(paper.experiment(n, plant=plants[0]), v)
        ch = tuple(c for c in ch if c.field not in change) + tuple(
            Change(f, val, why) for f, val in change.items())
        runs.append(Run(f"exp{n}-{v}-{key}", n, v, cfg.replace(**change, name=f"{cfg.name}, "
                                                                f"{why}"), ch,
                        group="readings", plant=plants[0]))
    return runs


def trials_to_halve(rms: Sequence[float] | np.ndarray) -> int | None:
    """The first trial (1-based) whose RMS is at or below the midpoint between the first
    trial's RMS and the run's best: a learning speed that drift after the best cannot hide.
    None for an empty run or one that never improves."""
    r = np.asarray(rms, dtype=float)
    if not r.size or not np.all(np.isfinite(r)) or r.min() >= r[0]:
        return None
    return int(np.flatnonzero(r <= 0.5 * (r[0] + r.min()))[0] + 1)


def _trace_trials(trials: int) -> list[int]:
    return sorted({0, min(99, trials - 1), trials - 1})


def _json(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json(x) for x in v]
    if isinstance(v, np.generic):
        return _json(v.item())
    return v


def reproduce(out: str | os.PathLike[str], trials: int = 150, *,
              experiments: Sequence[int] | None = None, plants: Sequence[str] | None = None,
              long_trials: int = LONG_TRIALS, progress: bool = True,
              threads: int | None = None) -> dict[str, Any]:
    """Runs everything and writes the report into `out`: `trials` trials per network
    experiment, `long_trials` in the long-run summary, on `plants` (default `REPORT_PLANTS`).
    Returns the `results.json` dict."""
    out = Path(out)
    if not isinstance(trials, int) or trials < 1:
        raise ValueError(f"trials: must be an int >= 1, got {trials!r}")
    plants = tuple(dict.fromkeys(plants or REPORT_PLANTS))
    unknown = [p for p in plants if p not in paper.PLANTS]
    if unknown:  # like a bad experiment, before any work (and any output)
        raise ValueError(f"plants: unknown plant {unknown[0]!r}; the named plants are "
                         f"{', '.join(paper.PLANTS)}")
    _parse_experiments(experiments)  # a bad experiment fails before any work (and any output)
    _check_out(out)
    t0 = time.perf_counter()
    def log(text: str) -> None:
        _progress.message(text, progress)

    default = plants[0]

    log("Table 3: stability analysis (eqs. 24, 27, 41-42)")
    table3 = stability.table3()

    # One pool for every section; the long runs queue behind the short ones (no idle tail).
    pool = ThreadPoolExecutor(max_workers=threads or os.cpu_count() or 1)
    # Nothing runs twice: Fig. 3's baselines (with their traces, for the figures) are also the
    # identification's, and Table 2 in the default reading on the default plant serves both the
    # identification and the readings.
    zn_default = identification.table2_jobs(paper.PLANTS[default], pool)
    log("Fig. 3: linear baselines, three trials each, on every plant")
    names = paper.BASELINES
    base_res = run_many([paper.baseline(n, plant=p) for p in plants for n in names], trials=3,
                        traces=True, trace_every=10, executor=pool)
    by_plant = {p: dict(zip(names, base_res[i * len(names):(i + 1) * len(names)], strict=True))
                for i, p in enumerate(plants)}
    baselines = by_plant[default]

    log(f"the plants against the robot's measurements: {', '.join(plants)} "
        "(Fig. 3, Table 2 as the paper ran it, section 4.1)")
    ident = {name: identification.evaluate(paper.PLANTS[name], executor=pool,
                                           baselines=by_plant[name],
                                           zn=zn_default if name == default else None)
             for name in plants}
    log(f"Table 2 in every reading on the {default} plant")
    zn_readings = identification.readings(paper.PLANTS[default], executor=pool,
                                          known={identification.ZNReading(): zn_default})

    runs = plan(trials, experiments, plants)

    def meanwhile(lasting: list[Result]) -> tuple[list[str], list[Path]]:
        """The sections that need only finished runs, drawn while the pool runs the sweep's
        last cells (no core idles through the figures)."""
        log("sensor faults: the robust variant under 0, 0.1 and 1 % encoder glitches")
        fault_lines, fault_figure = faults.report_section(out, trials=min(trials, 20))
        log("figures")
        main_runs = [r for r in runs if r.plant == default]
        figures = _figures(out, baselines, main_runs, trials)
        figures.append(Path(fault_figure))
        long_groups = [("experiment 4, 50 Hz, m = 400",
                        [(v, r) for v, r in zip(paper.VARIANTS, lasting, strict=True)])]
        figures.append(plots.rms_per_trial(long_groups, out / "fig_longrun_rms.png", log=True))
        figures.append(plots.max_weight_per_trial(long_groups, out / "fig_longrun_weights.png"))
        return fault_lines, figures

    lasting, table, (fault_lines, figures) = _network_runs(
        pool, runs, trials, long_trials, default, progress, meanwhile)
    pool.shutdown()

    tradeoff_figure(table, out / "fig_tradeoff.png")
    figures.append(out / "fig_tradeoff.png")
    data = _results_json(table3, by_plant, runs, plants, trials, long_trials)
    data["identification"] = {p: rows for p, rows in ident.items()}
    data["table2_readings"] = {"plant": default, "rows": zn_readings}
    data["tradeoff"] = {"grid": TRADEOFF_GRID, "rows": table.records()}
    data["faults"] = fault_lines
    data["longrun_report"] = (out / "longrun.md").is_file()
    data["longrun_summary"] = [
        {"variant": v, **r.drift, "max_weight_end": float(r.max_weight[-1])
         if r.max_weight.size else None, "diverged": r.diverged,
         "changes": [{"field": c.field, "value": c.value, "reason": c.reason}
                     for c in paper.variant_changes(paper.experiment(4, plant=default), v)]}
        for v, r in zip(paper.VARIANTS, lasting, strict=True)]
    data["claims"] = claims_matrix(data)
    data["figures"] = [p.name for p in figures]
    data["wall_time_s"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(_json(data), indent=1))
    (out / "report.md").write_text(link_docs(_markdown(data, runs, baselines, figures),
                                             docs_base(out)))
    log(f"wrote {out / 'report.md'} in {data['wall_time_s']:.1f} s")
    return data


def _network_runs(pool: Executor, runs: list[Run], trials: int, long_trials: int, plant: str,
                  progress: bool, meanwhile: Callable[[list[Result]], Any] = lambda _: None,
                  ) -> tuple[list[Result], SweepTable, Any]:
    """Runs the network runs of the report in `pool`: `runs` (each gets its result), the
    long-run summary (experiment 4 in every variant on `plant`, `long_trials` trials; its
    results, in `paper.VARIANTS` order) and the trade-off sweep (its table). The long runs are
    queued first, so no core idles through a long tail; the sweep's cells go in last, and run
    while the other runs do. Nothing runs twice: a run of a long run's configuration is that
    run's first trials (`Result.head`, the same bits), and a sweep cell of the configuration
    and trials of one of the report's runs takes that run's result (`sweep(known=...)`).
    Once `runs` and the long runs have their results, `meanwhile(long results)` runs in the
    calling thread while the pool still runs the sweep; its value is returned third."""
    def log(text: str) -> None:
        _progress.message(text, progress)

    log(f"long-run summary: experiment 4 in {len(paper.VARIANTS)} variants, {long_trials} trials")
    long_cfgs = [paper.variant(paper.experiment(4, plant=plant), v) for v in paper.VARIANTS]
    shared = {i: long_cfgs.index(r.config) for i, r in enumerate(runs)
              if long_trials >= trials and r.config in long_cfgs}
    long_traces = _trace_trials(trials) if shared else False
    lasting_f = [pool.submit(run, c, long_trials, traces=long_traces, trace_every=20)
                 for c in long_cfgs]
    own = [r for i, r in enumerate(runs) if i not in shared]
    log(f"Table 5, 25 Hz and the readings: {len(runs)} network runs of {trials} trials on "
        f"{len({r.plant for r in runs})} plant(s), {len(shared)} of them the long runs' first "
        "trials")
    own_f = [pool.submit(run, r.config, trials, traces=_trace_trials(trials), trace_every=20)
             for r in own]
    # The sweep's cells that are runs of the report's own, by configuration (the name aside).
    ours = list(zip([r.config for r in own], own_f, strict=True))
    if long_trials >= trials:
        ours += zip(long_cfgs, lasting_f, strict=True)
    tradeoff_base, _ = variant(paper.experiment(4, plant=plant), "learning")
    cells = grid_configs(tradeoff_base, TRADEOFF_GRID)
    known = {point: fut for point, cfg in cells.items() for c, fut in ours
             if c.replace(name=cfg.name) == cfg}
    # The sweep waits for its known cells in a thread of its own while the runs go on.
    with ThreadPoolExecutor(1) as driver:
        tradeoff = driver.submit(sweep, tradeoff_base, TRADEOFF_GRID, trials=trials,
                                 executor=pool, known=known)
        for r, res in zip(own, _collect(own_f, trials, progress), strict=True):
            r.result = res
        log(f"trade-off sweep: {len(cells)} runs of {trials} trials (frequency x layers, "
            f"experiment 4, learning variant), {len(known)} of them the report's own runs")
        lasting = [f.result() for f in lasting_f]
        for i, j in shared.items():
            runs[i].result = lasting[j].head(trials)
        value = meanwhile(lasting)
        table = tradeoff.result()
    return lasting, table, value


def _figures(out: Path, baselines: dict[str, Result], runs: list[Run], trials: int) -> list[Path]:
    figs = [plots.linear_baselines(baselines, out / "fig3_linear_baselines.png"),
            plots.deflection(baselines["backstepping"], out / "fig4_deflection.png")]
    by_key = {r.key: r for r in runs}

    def group(freq: float) -> list[tuple[str, Result]]:
        return [(f"exp {r.experiment} {r.config.update} m={r.config.layers} ({r.variant})",
                 r.result) for r in runs
                if r.group == "table5" and r.config.frequency_hz == freq
                and r.result is not None]

    groups = [(f"{f:g} Hz", group(f)) for f in (100.0, 50.0) if group(f)]
    if groups:
        figs.append(plots.rms_per_trial(groups, out / "fig5_rms_per_trial.png"))
        figs.append(plots.max_weight_per_trial(groups, out / "fig6_max_weight.png"))
    rows = []
    for row in _tables.TABLE5:
        got = {v: by_key.get(f"exp{row['id']}-{v}") for v in VARIANTS}
        if any(r is None for r in got.values()):
            continue
        rows.append({"label": f"exp {row['id']}\n{row['frequency_hz']:g} Hz {row['update']}",
                     "paper": row["final_rms_deg"],
                     **{v: _final(r.result) for v, r in got.items() if r is not None}})
    if rows:
        figs.append(plots.summary(rows, out / "fig7_summary.png"))
    trial = min(99, trials - 1)
    track = [(f"exp {r.experiment} ({r.variant})", r.result) for r in runs
             if r.group == "table5" and r.experiment in (3, 4) and r.result is not None]
    if track:
        figs.append(plots.tracking(track, out / "fig8_tracking.png", trial))
    hz25 = [(r.config.name, r.result) for r in runs if r.group == "hz25" and r.result]
    if hz25:
        figs.append(plots.rms_per_trial([("25 Hz", hz25)], out / "fig_25hz.png"))
    return figs


def _final(res: Result | None) -> float | None:
    if res is None or res.diverged or not res.rms_deg.size:
        return None
    return float(res.rms_deg[-1])


def _run_entry(r: Run) -> dict[str, Any]:
    res = r.result
    assert res is not None
    return {
        "id": r.experiment, "key": r.key, "variant": r.variant, "plant": r.plant,
        "frequency_hz": r.config.frequency_hz, "update": r.config.update,
        "layers": res.layers, "gamma": r.config.gamma, "nu": r.config.nu,
        "learn": list(r.config.learn), "rms_deg": res.rms_deg.tolist(),
        "max_weight": res.max_weight.tolist(), "saturation": res.saturation.tolist(),
        "final_rms_deg": _final(res),
        "trials_to_converge": None if res.diverged else trials_to_converge(res.rms_deg),
        "trials_to_halve": trials_to_halve(res.rms_deg),
        "diverged": res.diverged,
        "diverged_at": list(res.diverged_at) if res.diverged_at else None,
        "divergence_reason": res.divergence_reason,
        "changes": [{"field": c.field, "value": c.value, "reason": c.reason}
                    for c in r.changes],
        "config": r.config.to_dict(),
        "result": res.summary(),
    }


def _results_json(table3: dict[str, Any], by_plant: dict[str, dict[str, Result]],
                  runs: list[Run], plants: Sequence[str], trials: int,
                  long_trials: int) -> dict[str, Any]:
    def base(res: Result) -> dict[str, Any]:
        return {"rms_deg": res.rms_deg.tolist(), "diverged": res.diverged,
                "diverged_at": list(res.diverged_at) if res.diverged_at else None,
                "config": res.config.to_dict()}

    return {
        "baselines": {name: base(res) for name, res in by_plant[plants[0]].items()},
        "baselines_by_plant": {p: {name: base(res) for name, res in b.items()}
                               for p, b in by_plant.items()},
        "experiments": [_run_entry(r) for r in runs if r.group == "table5"],
        "hz25": [_run_entry(r) for r in runs if r.group == "hz25"],
        "network_readings": [_run_entry(r) for r in runs if r.group == "readings"],
        "gamma_reading": _gamma_reading(runs),
        "table3": table3,
        "config": {"trials": trials, "long_trials": long_trials,
                   "plants": {p: dict(paper.PLANTS[p]) for p in plants},
                   "default_plant": plants[0],
                   "rms_definition": "sqrt(mean over one trial's 2 kHz samples of e1^2 + e2^2)",
                   "trials_to_converge": CONVERGENCE,
                   "python": platform.python_version(), "machine": platform.machine()},
        "paper": {"table5": list(_tables.TABLE5), "fig3": dict(_tables.FIG3)},
    }


def load(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads `results.json`; every experiment and 25 Hz entry gains its `Result` under
    `"loaded"` (the result loader's round trip)."""
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not a results.json ({e})") from None
    for e in data.get("experiments", []) + data.get("hz25", []):
        e["loaded"] = Result.from_summary(e["result"])
    return data


def _gamma_reading(runs: list[Run]) -> list[dict[str, Any]]:
    """Experiments 1 (integrated) and 2 (delta) at 100 Hz in the learning variant, and
    experiment 1 with gamma = 0.2 kept in eq. (12): which reading of "the same gamma" gives
    the paper's 50 versus 120 trials. Speed: the trials to reach a common level, halfway
    between the first trial's RMS and the best RMS any of the three reached."""
    picks = {"exp2-learning": "delta rule (36), gamma = 0.2",
             "exp1-learning": "eq. (12) by Simpson, gamma / h = 20 (same step per update)",
             "exp1-learning-same-gamma": "eq. (12) by Simpson, gamma = 0.2 (same constant)"}
    chosen = [r for r in runs if r.key in picks and r.result is not None
              and r.result.rms_deg.size]
    if not chosen:
        return []
    start = max(float(r.result.rms_deg[0]) for r in chosen if r.result is not None)
    best = min(float(r.result.rms_deg.min()) for r in chosen if r.result is not None)
    level = 0.5 * (start + best)
    out = []
    for r in chosen:
        res = r.result
        assert res is not None
        below = np.flatnonzero(res.rms_deg <= level)
        out.append({"key": r.key, "reading": picks[r.key], "gamma": r.config.gamma,
                    "level_deg": level,
                    "trials_to_level": int(below[0] + 1) if below.size else None,
                    "trials_to_halve": trials_to_halve(res.rms_deg),
                    "trials_to_converge": None if res.diverged
                    else trials_to_converge(res.rms_deg),
                    "final_rms_deg": _final(res), "rms_deg": res.rms_deg.tolist()})
    return out


def _fmt(v: Any, spec: str = ".3g", none: str = "—") -> str:
    if v is None:
        return none
    if isinstance(v, float):
        return format(v, spec)
    return str(v)


def _markdown(data: dict[str, Any], runs: list[Run], baselines: dict[str, Result],
              figures: list[Path]) -> str:
    t3 = data["table3"]
    lines = ["# Reproduction of Richert, Masaud and Macnab", "",
             "Generated by `neuroadaptive reproduce`. Every number below comes from this run; "
             "the paper's values stand beside ours. Equation, table and figure numbers are the "
             "paper's. The reasoning behind each decision is in the project's documentation: "
             "docs/paper.md (what the paper leaves open and what was decided), "
             "docs/reproduction.md (how to read this report).", ""]
    lines += ["## Table 3: lambda_min(L)", "",
              "Case 1 (identical stiffness), theta2 = 0, gamma = 0.2, nu = 2, ||phi|| = 0.1, "
              "Table 1's data with a point-mass payload. Ours / paper:", "",
              "| payload (kg) | " + " | ".join(f"{f:g} Hz" for f in t3["frequencies_hz"]) + " |",
              "|---" * (1 + len(t3["frequencies_hz"])) + "|"]
    for p, ours, theirs in zip(t3["payloads_kg"], t3["lambda_min"], t3["paper"], strict=True):
        cells = [f"{_fmt(o, '.3g')} / {_fmt(q, '.3g')}" for o, q in zip(ours, theirs, strict=True)]
        lines.append(f"| {p:g} | " + " | ".join(cells) + " |")
    lines += ["", "The no-payload row reproduces the paper. The payload rows do not with a "
              "point-mass payload: the paper's payload carries more inertia "
              "(docs/paper.md#d1-natural-frequencies-and-the-payload-inertia). We "
              "report what the model gives and do not tune it to the table.", ""]
    lines += _plant_section(data)
    lines += ["## Fig. 3: linear baselines (three trials, 0.54 kg payload)", "",
              "| controller | paper | ours: RMS per trial (deg) |", "|---|---|---|"]
    paper_fig3 = {"backstepping": "5.0 deg", "pid_tuned": "8.2 deg",
                  "pid_pretuned": "unstable"}
    for name, res in baselines.items():
        ours = ", ".join(f"{v:.2f}" for v in res.rms_deg) or "—"
        if res.diverged and res.diverged_at:
            ours += f" (diverged at {res.diverged_at[0]:.1f} s)"
        lines.append(f"| {name} | {paper_fig3[name]} | {ours} |")
    lines += ["", "## Table 5: the network experiments", "",
              f"RMS after convergence is the last trial's RMS; {CONVERGENCE}.", "",
              "| plant | exp | rate | update | m | variant | final RMS ours (paper) | trials to "
              "converge ours (paper) | diverged |", "|---|---|---|---|---|---|---|---|---|"]
    table5 = {row["id"]: row for row in _tables.TABLE5}
    for e in data["experiments"]:
        row = table5[e["id"]]
        lines.append(
            f"| {e['plant']} | {e['id']} | {e['frequency_hz']:g} Hz | {e['update']} | "
            f"{e['layers']} | {e['variant']} | {_fmt(e['final_rms_deg'])} "
            f"({row['final_rms_deg']}) | "
            f"{_fmt(e['trials_to_converge'])} ({_fmt(row['trials_to_converge'])}) | "
            f"{_at(e)} |")
    lines += ["", "### 25 Hz", "", "| plant | update | m | variant | final RMS | diverged |",
              "|---|---|---|---|---|---|"]
    for e in data["hz25"]:
        lines.append(f"| {e['plant']} | {e['update']} | {e['layers']} | {e['variant']} | "
                     f"{_fmt(e['final_rms_deg'])} | {_at(e)} |")
    if data.get("network_readings"):
        lines += ["", "### The network's readings", "",
                  "Section 4.4's \"||phi|| <= 0.1\" read as 0.1 per active cell rather than "
                  "over the m active cells (docs/paper.md#d3-weight-update-scaling), and all six "
                  "outputs learning where the learning variant lets only u_k learn "
                  "(docs/paper.md#d4-bursting-and-which-outputs-learn); beside them the same "
                  "experiment as Table 5 ran it:", "",
                  "| run | first trial RMS | final RMS | best RMS | diverged |",
                  "|---|---|---|---|---|"]
        ref = {(e["id"], e["variant"]): e for e in data["experiments"]
               if e["plant"] == data["config"]["default_plant"]}
        for e in data["network_readings"]:
            for x, label in ((ref.get((e["id"], e["variant"])), "as in Table 5"),
                             (e, e["changes"][-1]["reason"])):
                if x is None:
                    continue
                lines.append(f"| exp {x['id']} {x['variant']}, {label} | "
                             f"{_fmt(x['rms_deg'][0] if x['rms_deg'] else None)} | "
                             f"{_fmt(x['final_rms_deg'])} | "
                             f"{_fmt(min(x['rms_deg']) if x['rms_deg'] else None)} | {_at(x)} |")
    lines += ["", "### The reading of \"the same gamma\" (section 4.5)", "",
              "The paper compares the delta rule with eq. (12) integrated 'when using the same "
              "adaptation rate constant gamma' and reports 50 against 120 trials at 100 Hz. "
              "Eq. (36) has no h, eq. (12) integrated over h does, so the two readings differ by "
              "h = 0.01 per update (docs/paper.md#d14-the-integrated-update-and-the-same-gamma). "
              "Learning speed: the trials each run needs to reach a common "
              "level, halfway between the first trial's RMS and the best any of them reached"
              + (f" ({data['gamma_reading'][0]['level_deg']:.3g} deg)"
                 if data["gamma_reading"] else "") + ":", "",
              "| run | gamma | trials to the level | trials to converge | final RMS (deg) |",
              "|---|---|---|---|---|"]
    for g in data["gamma_reading"]:
        lines.append(f"| {g['reading']} | {g['gamma']:g} | {_fmt(g['trials_to_level'])} | "
                     f"{_fmt(g['trials_to_converge'])} | {_fmt(g['final_rms_deg'])} |")
    lines += ["", "## Configuration", "",
              "Constants as the paper states them (section 4.4): Lambda = G_i = 1, gamma = 0.2, "
              "nu = 2, ||phi|| <= 0.1, q = 10, 40,000 cells, 14 inputs (Table 4 ranges), "
              "2 kHz feedback, encoders and the velocity filter (omega_f = 25 pi rad/s, "
              "zeta = 0.707), +-1 N m saturation. The paper's 'numerical integration based "
              f"on the 5th-order Simpson's rule' is the causal rule `{paper.INTEGRATED_RULE}` "
              "(h/12 (5 f_k + 8 f_(k-1) - f_(k-2))). The `learning` variant changes:", "",
              "| field | value | reason |", "|---|---|---|"]
    seen: set[tuple[str, str]] = set()
    for r in runs:
        for c in r.changes:
            key = (c.field, _fmt(c.value))
            if key not in seen:
                seen.add(key)
                lines.append(f"| {c.field} | {_fmt(c.value)} | {c.reason} |")
    lines += ["", "## The trade-off (sweep)", "",
              "Final RMS (deg) of experiment 4's learning variant over network rate x layers "
              "(x: diverged):", "", "| rate \\ layers | "
              + " | ".join(str(m) for m in TRADEOFF_GRID["layers"]) + " |",
              "|---" * (1 + len(TRADEOFF_GRID["layers"])) + "|"]
    cells = {(r["frequency_hz"], r["layers"]): r for r in data["tradeoff"]["rows"]}
    for f in TRADEOFF_GRID["frequency_hz"]:
        row = [cells.get((f, m)) for m in TRADEOFF_GRID["layers"]]
        lines.append(f"| {f:g} Hz | " + " | ".join(
            "—" if r is None else "x" if r["diverged"] else _fmt(r["final_rms_deg"])
            for r in row) + " |")
    lines += _longrun_lines(data)
    lines += ["", *data.get("faults", [])]
    lines += ["", *_claims_lines(data, baselines)]
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    lines += ["", f"Wall time: {data['wall_time_s']:.1f} s. RMS: "
              f"{data['config']['rms_definition']}.", ""]
    return "\n".join(lines)


def _longrun_lines(data: dict[str, Any]) -> list[str]:
    """The long-run summary: does each variant's learning last over a thousand trials?"""
    rows = data.get("longrun_summary") or []
    if not rows:
        return []
    lines = ["", f"## Does the learning last? ({data['config']['long_trials']} trials)", "",
             "Experiment 4 in each named variant (`neuroadaptive.paper.variant`); the "
             "`robust` variant adds output smoothing (the change of the network output "
             "between consecutive samples is penalised; docs/paper.md#robust-weight-updates) "
             f"with the parameters {paper.ROBUST} from the tuning sweep. The full study, "
             "every modification over 2000 trials on experiments 2 and 4 with a Monte Carlo "
             "over the plant, is `neuroadaptive longrun --out DIR`"
             + (" ([longrun.md](longrun.md), in this folder)." if data.get("longrun_report")
                else " (run it with this folder as DIR and this report links it)."), "",
             "| variant | best RMS (trial) | final RMS (last 10) | final / best | trend | "
             "max abs w end | weight growth |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['variant']} | {_fmt(r['best_rms_deg'])} ({r['best_trial']}) | "
                     f"{_fmt(r['final_rms_deg'])} | {_fmt(r['final_over_best'])} | "
                     f"{_fmt(r['trend'])} | {_fmt(r['max_weight_end'])} | "
                     f"{_fmt(r['weight_growth'])} |")
    return lines


#: A reference to the project's documentation, from the project's root: `docs/PAGE.md#anchor`
#: (comments, change reasons and the report all use this form).
DOCS_REF = re.compile(r"docs/([a-z_]+)\.md(#[a-z0-9-]+)?")


def docs_base(out: str | os.PathLike[str]) -> str | None:
    """The project's `docs/` folder relative to the report folder `out`, when `out` lies inside
    a checkout or an unpacked sdist (a parent folder holds `docs/paper.md`); None otherwise."""
    here = Path(out).resolve()
    for d in (here, *here.parents):
        if (d / "docs" / "paper.md").is_file():
            return Path(os.path.relpath(d / "docs", here)).as_posix()
    return None


def link_docs(text: str, base: str | None) -> str:
    """Every `docs/PAGE.md#anchor` reference in `text` as a Markdown link relative to the
    report's folder (`base`, from `docs_base`); without one (a report written outside the
    project's tree) the references stay as code text naming the page in the project's source.
    An item of docs/paper.md (`#d3-...`) is shown by its label (D3)."""
    def one(m: re.Match[str]) -> str:
        page, anchor = m.group(1), m.group(2) or ""
        item = re.match(r"#(d\d+)-", anchor)
        label = f"{page}.md {item.group(1).upper()}" if item else f"{page}.md"
        if base is None:
            return f"`{m.group(0)}`"
        return f"[{label}]({base}/{page}.md{anchor})"

    return DOCS_REF.sub(one, text)


def _at(e: dict[str, Any]) -> str:
    if not e["diverged"]:
        return "no"
    t, trial = e["diverged_at"]
    return f"yes, trial {trial + 1} (t = {t:.1f} s)"


def _plant_section(data: dict[str, Any]) -> list[str]:
    """The plants held against every measurement of the robot without the network, and Table
    2's experiment in every reading."""
    plants = data["config"]["plants"]
    ident = data.get("identification", {})
    names = list(plants)
    lines = ["## The plants against the robot's own measurements", "",
             "The paper does not give the robot's friction, its drives' dynamics or its "
             "payload's inertia. Each plant below is a set of those parameters "
             "(`neuroadaptive.paper.PLANTS`); the first is the default, on which the figures, "
             "the trade-off and the long-run summary run. Every measurement the paper reports "
             "of the robot without the network, on each plant "
             "(docs/paper.md#d20-the-identification): the model's value, its relative residual "
             "(model / paper - 1) and whether it lies within 15 % (or the observation holds).",
             "", "| parameter | " + " | ".join(names) + " |", "|---" * (1 + len(names)) + "|"]
    for k in next(iter(plants.values())):
        lines.append(f"| {k} | " + " | ".join(_fmt(plants[p][k]) for p in names) + " |")
    if ident:
        lines += ["", "| measurement | paper | " + " | ".join(
            f"{p}: model (residual)" for p in names) + " |", "|---" * (2 + len(names)) + "|"]
        first = ident[names[0]]
        for i, row in enumerate(first):
            cells = []
            for p in names:
                r = ident[p][i]
                res = "" if r["residual"] is None else f" ({r['residual']:+.0%})"
                cells.append(f"{_fmt(r['model'])}{res} {'✓' if r['within'] else '✗'}")
            note = f" ({row['note']})" if row["note"] else ""
            lines.append(f"| {row['name']}, {row['source']}{note} | {_fmt(row['paper'])} | "
                         + " | ".join(cells) + " |")
        lines += ["", "Within 15 %: " + ", ".join(
            f"{p} {sum(bool(r['within']) for r in ident[p])} of {len(ident[p])}"
            for p in names) + "."]
    zn = data.get("table2_readings")
    if zn:
        payloads = (0.0, float(_tables.PLATFORM["payload_kg"]))
        t2 = {m.kind + str(m.joint + 1) + ("p" if m.payload else ""): m.value
              for m in identification.MEASUREMENTS if m.kind in ("ku", "pu")}
        hi = identification.ZNReading().kp_range[1]
        lines += ["", f"Table 2 in every reading of section 4.2's procedure, on the "
                  f"{zn['plant']} plant (docs/paper.md#d6-table-2-ziegler-nichols-on-the-model): "
                  "Ku (N m/rad) and Pu (s) per joint without / with the payload (none: no gain "
                  f"up to {hi:g} N m/rad sustains the oscillation); paper: Ku {t2['ku1']:g} / "
                  f"{t2['ku1p']:g} and {t2['ku2']:g} / {t2['ku2p']:g}, Pu {t2['pu1']:g} / "
                  f"{t2['pu1p']:g} and {t2['pu2']:g} / {t2['pu2p']:g}.", "",
                  "| reading | Ku1 | Pu1 | Ku2 | Pu2 |", "|---|---|---|---|---|"]
        by: dict[str, dict[tuple[int, float], dict[str, Any]]] = {}
        for r in zn["rows"]:
            by.setdefault(r["reading"], {})[(r["joint"], r["payload_kg"])] = r

        def one(v: float | None) -> str:
            return "none" if v is None or not math.isfinite(v) else _fmt(v)

        def pair(cells: dict[tuple[int, float], dict[str, Any]], j: int, key: str) -> str:
            return " / ".join(one(cells.get((j, p), {}).get(key)) for p in payloads)

        for name, cells in by.items():
            lines.append(f"| {name} | {pair(cells, 1, 'Ku')} | {pair(cells, 1, 'Pu_s')} | "
                         f"{pair(cells, 2, 'Ku')} | {pair(cells, 2, 'Pu_s')} |")
    return lines + [""]


#: The claims of the matrix: key -> the paper's statement (section 4.5) and its numbers.
CLAIMS: dict[str, str] = {
    "learns": "the network reduces the error in every experiment (final RMS below 80 % of the "
              "first trial's)",
    "delta_beats_integration": "at 100 Hz the delta rule ends better than integration "
                               "(exp 2 1.18 vs exp 1 1.36 deg)",
    "slower_and_larger_is_better": "slowing to 50 Hz and doubling m improves the delta rule "
                                   "(exp 4 0.871 vs exp 2 1.18 deg)",
    "integration_worse_at_50": "integration gets worse at 50 Hz (exp 3 1.63 vs exp 1 1.36 deg)",
    "delta_converges_faster": "at 100 Hz the delta rule converges in fewer trials "
                              "(exp 2 50 vs exp 1 120)",
    "first_trial_is_the_baseline": "the first trial with the integrated update is about the "
                                   "backstepping baseline (exp 1 and 3, within 15 %)",
    "25hz_fails": "at 25 Hz both methods fail (diverge, or end no better than the plant's "
                  "backstepping baseline)",
}


def _verdict(ok: bool | None, detail: str) -> dict[str, Any]:
    return {"verdict": "cannot compare" if ok is None else
            "reproduced" if ok else "not reproduced", "detail": detail}


def _better(better: float | None, worse: float | None) -> dict[str, Any]:
    """Whether `better` is clearly below `worse` (a relative difference of CLEAR_DIFFERENCE)."""
    if better is None or worse is None:
        return _verdict(None, "a run diverged")
    clear = abs(worse - better) >= CLEAR_DIFFERENCE * max(better, worse)
    note = "" if clear else f" (no clear difference: under {CLEAR_DIFFERENCE:.0%})"
    return _verdict(clear and better < worse, f"{better:.3g} vs {worse:.3g} deg{note}")


def claims_matrix(data: dict[str, Any]) -> list[dict[str, Any]]:
    """Every claim of `CLAIMS` on every plant and variant of the run: one entry each with
    `claim`, `plant`, `variant`, `verdict` ("reproduced", "not reproduced" or "cannot
    compare") and the numbers behind it (`detail`)."""
    exps = {(e["plant"], e["id"], e["variant"]): e for e in data["experiments"]}
    out = []
    for plant in data["config"]["plants"]:
        bs = data["baselines_by_plant"][plant]["backstepping"]["rms_deg"]
        for v in VARIANTS:
            e = {n: exps.get((plant, n, v)) for n in (1, 2, 3, 4)}
            f = {n: x["final_rms_deg"] for n, x in e.items() if x is not None}
            got: dict[str, dict[str, Any]] = {}
            ran = [n for n, x in e.items() if x is not None]
            if ran:
                learned = [n for n in ran if e[n]["rms_deg"] and e[n]["final_rms_deg"] is not None
                           and e[n]["final_rms_deg"] < 0.8 * e[n]["rms_deg"][0]]
                got["learns"] = _verdict(len(learned) == len(ran),
                                         f"learned: experiments {learned or 'none'} of {ran}")
            if e[1] and e[2]:
                got["delta_beats_integration"] = _better(f[2], f[1])
                c1, c2 = e[1]["trials_to_converge"], e[2]["trials_to_converge"]
                got["delta_converges_faster"] = _verdict(
                    None if c1 is None or c2 is None else c2 < c1,
                    f"{_fmt(c2, none='not converged')} vs {_fmt(c1, none='not converged')} "
                    "trials")
            if e[2] and e[4]:
                got["slower_and_larger_is_better"] = _better(f[4], f[2])
            if e[1] and e[3]:
                got["integration_worse_at_50"] = _better(f[1], f[3])
            firsts = [(n, e[n]["rms_deg"][0]) for n in (1, 3) if e[n] and e[n]["rms_deg"]]
            if firsts and bs:
                near = all(abs(x / bs[0] - 1.0) <= 0.15 for _, x in firsts)
                got["first_trial_is_the_baseline"] = _verdict(near, ", ".join(
                    f"exp {n} {x:.3g}" for n, x in firsts) + f" vs the baseline {bs[0]:.3g} deg")
            hz = [x for x in data["hz25"] if x["plant"] == plant and x["variant"] == v]
            if hz and bs:
                # Relative to the plant: on a plant whose baseline is 5 deg, 5 deg is no failure
                # of the network's, only no gain from it.
                worst = math.sqrt(float(np.mean(np.square(bs))))
                failed = [x for x in hz if x["diverged"] or (x["final_rms_deg"] or 0) >= worst]
                got["25hz_fails"] = _verdict(len(failed) == len(hz), ", ".join(
                    f"{x['update']}: " + ("diverged" if x["diverged"] else
                                          f"{_fmt(x['final_rms_deg'])} deg") for x in hz)
                    + f" against the baseline's {worst:.3g} deg")
            out += [{"claim": c, "plant": plant, "variant": v, **got[c]} for c in CLAIMS
                    if c in got]
    return out


def claims(data: dict[str, Any], baselines: dict[str, Result]) -> list[str]:
    """The claims outside the matrix (Table 3, Fig. 3 on each plant, the reading of "the same
    gamma"), each with whether this run reproduces it and why."""
    out = []
    t3 = data["table3"]
    row0 = t3["lambda_min"][0]
    ok = all(abs(o - q) <= 0.1 * abs(q) for o, q in zip(row0, t3["paper"][0], strict=True))
    out.append(f"Table 3, no payload: {'reproduced' if ok else 'NOT reproduced'} "
               f"({', '.join(f'{v:.3g}' for v in row0)}).")
    signs = [[v > 0 for v in r] for r in t3["lambda_min"]]
    paper_signs = [[v > 0 for v in r] for r in t3["paper"]]
    out.append("Table 3, which rates are stable with a payload: "
               + ("reproduced" if signs == paper_signs else
                  "NOT reproduced with a point-mass payload (50 Hz comes out unstable)") + ".")
    for plant, rows in data.get("identification", {}).items():
        fig3 = [r for r in rows if r["source"] == "Fig. 3"]
        held = sum(bool(r["within"]) for r in fig3)
        out.append(f"Fig. 3 on the {plant} plant (what the robot showed without the network): "
                   f"{held} of {len(fig3)} observations within 15 % or holding ("
                   + "; ".join(f"{r['name']}: {_fmt(r['model'])} against {r['paper']}"
                               for r in fig3) + "); these are identification data, not "
                   "predictions.")
    g = {e["key"]: e for e in data.get("gamma_reading", [])}
    if {"exp1-learning", "exp2-learning", "exp1-learning-same-gamma"} <= set(g):
        d, step, const = (g[k]["trials_to_level"] for k in
                          ("exp2-learning", "exp1-learning", "exp1-learning-same-gamma"))
        def near(t: int | None) -> bool:  # within a factor 1.5 of the paper's 120 / 50 = 2.4
            return d is not None and t is not None and 1.6 <= t / d <= 3.6

        match = [name for name, t in (("same step", step), ("same constant", const)) if near(t)]
        out.append("'The same gamma' (delta 50 trials, integrated 120: a ratio of 2.4): with "
                   f"the same step per update the integrated rule needs {_fmt(step)} trials "
                   f"against the delta rule's {_fmt(d)}; with the same constant in eq. (12) "
                   f"it needs {_fmt(const) if const else 'more than the run'} — "
                   + (f"reproduced by the {match[0]} reading." if match else
                      "neither reading gives the paper's ratio, NOT reproduced."))
    return out


def _claims_lines(data: dict[str, Any], baselines: dict[str, Result]) -> list[str]:
    """The claims section: the matrix (claim x plant and variant), its details, the rest."""
    matrix = data["claims"]
    cols = list(dict.fromkeys((c["plant"], c["variant"]) for c in matrix))
    cell = {(c["claim"], c["plant"], c["variant"]): c for c in matrix}
    mark = {"reproduced": "yes", "not reproduced": "**no**", "cannot compare": "—"}
    lines = ["## Claims", "",
             "Each claim of section 4.5 on each plant and variant: *yes* when the run "
             "reproduces it, **no** when it does not, — when a run diverged before it could "
             "be compared. The numbers behind each cell follow the table.", "",
             "| claim | " + " | ".join(f"{p} / {v}" for p, v in cols) + " |",
             "|---" * (1 + len(cols)) + "|"]
    for key, text in CLAIMS.items():
        if not any((key, p, v) in cell for p, v in cols):
            continue
        lines.append(f"| {text} | " + " | ".join(
            mark[cell[(key, p, v)]["verdict"]] if (key, p, v) in cell else "—"
            for p, v in cols) + " |")
    lines += [""]
    for key, text in CLAIMS.items():
        got = [c for c in matrix if c["claim"] == key]
        if got:
            lines.append(f"- {text[0].upper() + text[1:]}: " + "; ".join(
                f"{c['plant']} / {c['variant']} {c['detail']}" for c in got) + ".")
    return lines + [""] + [f"- {c}" for c in claims(data, baselines)]


def _first(res: Result) -> float | None:
    return float(res.rms_deg[0]) if res.rms_deg.size else None


#: Relative RMS differences below this are not counted as an improvement (trial-to-trial
#: variation of a settled run is of this order).
CLEAR_DIFFERENCE = 0.03
