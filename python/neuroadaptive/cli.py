"""The `neuroadaptive` command line."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from neuroadaptive.experiment import ExperimentConfig


def _demo(args: argparse.Namespace) -> int:
    """A hashed CMAC learning y = sin(2 pi x1) cos(pi x2) by the delta rule (eq. 36)."""
    import neuroadaptive as na

    rng = np.random.default_rng(args.seed)
    cmac = na.Cmac([0.0, 0.0], [1.0, 1.0], outputs=1, layers=args.layers, quantization=10,
                   memory=args.memory, norm=1.0, seed=args.seed)

    def target(x: np.ndarray) -> np.ndarray:
        return np.sin(2 * np.pi * x[..., 0]) * np.cos(np.pi * x[..., 1])

    grid = np.stack(np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41)), -1).reshape(-1, 2)
    # With ||phi|| = 1 the delta rule's step gamma ||phi||^2 = gamma: 0.5 halves the error.
    gamma = 0.5
    print(f"CMAC: 2 inputs, {cmac.layers} layers, q = 10, {cmac.memory} cells; "
          f"delta rule (36), gamma = {gamma}, nu = 0; target sin(2 pi x1) cos(pi x2)")
    print(f"{'epoch':>5} {'samples':>8} {'rms error':>10} {'max |w|':>9}")
    for epoch in range(args.epochs + 1):
        err = cmac.output_batch(grid)[:, 0] - target(grid)
        print(f"{epoch:5d} {epoch * args.samples:8d} {math.sqrt(np.mean(err**2)):10.5f} "
              f"{cmac.max_abs_weight:9.4f}")
        if epoch == args.epochs:
            break
        for x in rng.random((args.samples, 2)):
            e = target(x) - cmac.output(x)[0]
            cmac.delta_update(x, [e], gamma, 0.0)
    return 0


def _run(args: argparse.Namespace) -> int:
    """One closed-loop experiment, printing the RMS error per trial."""
    import neuroadaptive as na

    if args.baseline:
        cfg = na.paper.baseline(args.baseline, plant=args.plant)
    else:
        cfg = na.paper.experiment(args.experiment, plant=args.plant)
        if args.variant:
            cfg = na.paper.variant(cfg, args.variant)
    changes = dict(_parse_set(s) for s in args.set)
    if changes:
        cfg = cfg.replace(**changes)
    res = na.run(cfg, trials=args.trials, progress=not args.quiet,
                 **({"checkpoint": args.checkpoint, "checkpoint_every": args.checkpoint_every}
                    if args.checkpoint else {}))
    if args.json:
        print(json.dumps(res.summary()))
        return 0
    print(f"{cfg.name}: {cfg.frequency_hz:g} Hz, {res.layers} layers, update {cfg.update}, "
          f"gamma {cfg.gamma:g}, nu {cfg.nu:g}")
    print(f"{'trial':>5} {'rms deg':>9} {'max|e| deg':>10} {'max |w|':>9} {'sat':>6}")
    for k in range(res.trials):
        print(f"{k + 1:5d} {res.rms_deg[k]:9.3f} {res.max_error_deg[k]:10.3f} "
              f"{res.max_weight[k]:9.4f} {res.saturation[k]:6.3f}")
    if res.diverged:
        t, trial = res.diverged_at or (float("nan"), -1)
        print(f"diverged at t = {t:.3f} s in trial {trial + 1}: {res.divergence_reason}")
    d = res.drift
    if d["best_rms_deg"] is not None:
        growth = d["weight_growth"]
        print(f"best rms {d['best_rms_deg']:.3f} deg at trial {d['best_trial']}; final (last 10) "
              f"{d['final_rms_deg']:.3f} deg = {d['final_over_best']:.2f} x best; max |w| growth "
              f"over the second half "
              f"{'-' if growth is None else f'{growth:.2f} x'}")
    if args.out:
        res.save(args.out)
        print(f"saved {args.out}")
    return 0


def _scheduler(args: argparse.Namespace) -> tuple[Any, Any]:
    """The executor of `--scheduler` and its client (both None without it)."""
    if not args.scheduler:
        return None, None
    try:
        from distributed import Client
    except ImportError:
        raise ValueError("--scheduler needs Dask: pip install 'neuroadaptive[dask]'") from None
    client = Client(args.scheduler, timeout=args.timeout)
    return client.get_executor(), client


def _longrun(args: argparse.Namespace) -> int:
    """The long-run study (`neuroadaptive.longrun`), or with --tune the robust preset's
    tuning sweep."""
    from neuroadaptive import longrun

    out = os.path.abspath(args.out)
    executor, client = _scheduler(args)
    try:
        if args.tune_preset:
            candidates, seed, distributions = longrun.CANDIDATE_SETS[args.candidates]
            res = longrun.tune_preset(
                args.draws or 6, args.preset_trials, executor=executor, out=out,
                progress=not args.quiet, test=args.test, candidates=candidates, seed=seed,
                distributions=distributions)
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, "tune_preset.json"), "w") as fh:
                json.dump(res, fh, indent=1)
            for s in res["scores"]:
                print(f"{s['candidate']}: learns on {s['learns']} of {s['runs']} runs, learns "
                      f"and lasts on {s['passes']}, median "
                      f"last / baseline {s['median_last_over_baseline']:.3f}, "
                      f"{s['diverged']} diverged")
            print(f"choice: {res['choice']}; wrote {os.path.join(out, 'tune_preset.json')}")
            return 0
        if args.tune:
            res = longrun.tune(args.trials, executor=executor, out=out, progress=not args.quiet)
            os.makedirs(out, exist_ok=True)
            with open(os.path.join(out, "tune.json"), "w") as fh:
                json.dump(res, fh, indent=1)
            print(f"tuning choice: {res['choice']} (paper.ROBUST is {longrun.paper.ROBUST}); "
                  f"wrote {os.path.join(out, 'tune.json')}")
            return 0
        data = longrun.longrun(out, args.trials, draws=args.draws, mc_trials=args.mc_trials,
                               seed=args.seed, executor=executor, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"interrupted: finished runs are kept in {out}; run the same command to resume",
              file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    print(f"wrote {os.path.join(out, 'longrun.md')}, longrun.json and "
          f"{len(data['figures'])} figures ({data['wall_s']:.0f} s)")
    return 0


def _rl(args: argparse.Namespace) -> int:
    """The side-by-side of the CMAC and a residual PPO policy (`neuroadaptive.envs.study`)."""
    try:
        import stable_baselines3  # noqa: F401

        from neuroadaptive.envs import study
    except ImportError as e:
        print(f'neuroadaptive rl: needs the [rl] extra: pip install "neuroadaptive[rl]" ({e})',
              file=sys.stderr)
        return 2
    plants = [p for p in args.plants.split(",") if p] or None
    data = study.study(args.out, budget_trials=args.budget_trials, plants=plants,
                       seed=args.seed, progress=not args.quiet)
    for name, row in data["plants"].items():
        c, r = row["cmac"], row["rl"]
        print(f"{name}: backstepping {row['baseline_rms_deg']:.3f} deg; after "
              f"{data['budget_trials']} trials CMAC {c['final_rms_deg']:.3f} deg "
              f"({c['wall_s']:.0f} s), PPO residual {r['final_rms_deg']:.3f} deg "
              f"({r['wall_s']:.0f} s)")
    out = os.path.abspath(args.out)
    print(f"wrote {os.path.join(out, 'rl.md')}, rl.json and rl.png")
    return 0


def _number(text: str) -> int | float:
    """A number as typed: `25` stays an int, `0.5` a float (so JSON echoes it unchanged)."""
    value = float(text)
    if value.is_integer() and "." not in text and "e" not in text.lower():
        return int(value)
    return value


def _table3(args: argparse.Namespace) -> int:
    """Table 3 (lambda_min(L), eq. 41) beside the paper's values, or as JSON."""
    from neuroadaptive import stability

    res = stability.table3(args.payloads, args.frequencies, gamma=args.gamma, nu=args.nu,
                           phi_norm=args.phi_norm, theta2=args.theta2, points=args.points,
                           case=args.case, payload_inertia=args.payload_inertia)
    if args.json:
        print(json.dumps(res))
    else:
        print(stability.format_table3(res))
    return 0


def _reproduce(args: argparse.Namespace) -> int:
    """Every analysis and experiment of the paper, and the report."""
    from neuroadaptive import report

    experiments = [int(e) for e in args.experiments.split(",")] if args.experiments else None
    plants = [p for p in args.plants.split(",") if p] or None
    report.reproduce(args.out, trials=args.trials, experiments=experiments, plants=plants,
                     progress=not args.quiet)
    return 0


def _identify(args: argparse.Namespace) -> int:
    """The identification of one structure against the robot's measurements."""
    from neuroadaptive import identification as idn

    exclude = [m.name for m in idn.MEASUREMENTS if any(k and k in m.name for k in args.exclude)]
    if args.exclude and not exclude:
        raise ValueError(f"--exclude: no measurement's name contains {args.exclude!r}; the "
                         f"names are {', '.join(m.name for m in idn.MEASUREMENTS)}")
    r = idn.identify(args.structure, screen=args.screen, samples=args.samples,
                     starts=args.starts, evaluations=args.evaluations, seed=args.seed,
                     free_reading=("deflection",), exclude=exclude, progress=not args.quiet)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "identification.json")
    with open(path, "w") as f:
        json.dump(r.to_dict(), f, indent=1)
    print(f"{args.structure}: {r.within} of {len(r.rows)} measurements within "
          f"{idn.TOLERANCE:.0%}, objective {r.objective:.4g}, deflection "
          f"{r.reading['deflection']:.4g} rad")
    for k, v in r.plant.items():
        print(f"  {k} = {v}")
    for row in r.rows:
        print(f"  {'ok ' if row['within'] else 'off'} {row['name']}: paper {row['paper']}, "
              f"model {row['model'] if isinstance(row['model'], str) else round(row['model'], 4)}")
    print(f"wrote {os.path.abspath(path)}")
    return 0


def _parse_set(text: str) -> tuple[str, object]:
    """`field=value` with value parsed as JSON when it can be (numbers, lists, booleans)."""
    if "=" not in text:
        raise ValueError(f"--set: expected field=value, got {text!r}")
    key, raw = text.split("=", 1)
    try:
        value: object = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    if isinstance(value, list):
        value = tuple(value)
    return key.strip(), value


def _parse_scalar(text: str) -> object:
    """One sweep value: int, float, true/false, a JSON list (for pair and tuple fields), else
    the string itself."""
    t = text.strip()
    if t.lower() in ("true", "false"):
        return t.lower() == "true"
    for kind in (int, float):
        try:
            return kind(t)
        except ValueError:
            pass
    if t.startswith("["):
        try:
            return tuple(json.loads(t))
        except json.JSONDecodeError:
            raise ValueError(f"--param: bad list value {t!r}") from None
    return t


def _split_values(raw: str) -> list[str]:
    """Splits on the commas outside brackets: `[1,0],[0,1]` is two values."""
    parts, depth, cur = [], 0, ""
    for ch in raw:
        depth += (ch == "[") - (ch == "]")
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    parts.append(cur)
    return parts


def _parse_param(text: str) -> tuple[str, list[object]]:
    """`field=v1,v2,...` for `sweep --param`."""
    if "=" not in text:
        raise ValueError(f"--param: expected field=v1,v2,..., got {text!r}")
    key, raw = text.split("=", 1)
    parts = _split_values(raw)
    if any(not p.strip() for p in parts):
        raise ValueError(f"--param {key.strip()}: empty value in {raw!r}")
    return key.strip(), [_parse_scalar(p) for p in parts]


def _base_config(name: str) -> ExperimentConfig:
    """`experimentN` (Table 5 row N) or one of Fig. 3's baselines."""
    import neuroadaptive as na

    if name.startswith("experiment") and name.removeprefix("experiment").strip().isdigit():
        return na.paper.experiment(int(name.removeprefix("experiment")))
    if name in na.paper.BASELINES:
        return na.paper.baseline(name)
    raise ValueError(f"--base: must be experiment1-4 or one of "
                     f"{', '.join(na.paper.BASELINES)}, got {name!r}")


def _check_values(base: ExperimentConfig, grid: dict[str, list[object]]) -> None:
    """A value is bad when no combination containing it makes a valid configuration."""
    import itertools

    names = list(grid)
    ok: dict[tuple[str, int], bool] = {}
    why: dict[tuple[str, int], str] = {}
    for idx in itertools.product(*(range(len(grid[n])) for n in names)):
        point = {n: grid[n][i] for n, i in zip(names, idx, strict=True)}
        try:
            base.replace(**point)
            valid, msg = True, ""
        except (ValueError, TypeError) as e:
            valid, msg = False, str(e)
        for n, i in zip(names, idx, strict=True):
            ok[n, i] = ok.get((n, i), False) or valid
            why.setdefault((n, i), msg)
    for (n, i), valid in ok.items():
        if not valid:
            raise ValueError(f"--param {n}={grid[n][i]!r}: {why[n, i]}")


def _sweep(args: argparse.Namespace) -> int:
    """A parameter sweep on Dask: DIR/sweep.csv and the trade-off figures."""
    from pathlib import Path

    from neuroadaptive import sweep_plots
    from neuroadaptive.sweep import sweep

    base = _base_config(args.base)
    changes = dict(_parse_set(s) for s in args.set)
    if changes:
        base = base.replace(**changes)
    grid: dict[str, list[object]] = {}
    for text in args.param:
        key, values = _parse_param(text)
        grid.setdefault(key, []).extend(v for v in values if v not in grid.get(key, []))
    if not grid:
        raise ValueError("--param: give at least one field=v1,v2,...")
    unknown = sorted(set(grid) - set(base.to_dict(full=True)))
    if unknown:
        raise ValueError(f"--param: unknown ExperimentConfig field(s): {', '.join(unknown)}")
    _check_values(base, grid)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    executor, client = _scheduler(args)
    try:
        table = sweep(base, grid, trials=args.trials, samples=args.samples, seed=args.seed,
                      executor=executor, out=out / "sweep.csv", workers=args.workers,
                      progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"neuroadaptive: interrupted; the finished rows are in {out / 'sweep.csv'}: "
              f"run the same command again to resume", file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    paths = sweep_plots.plots(table, out)
    rows = table.records()
    failed = [r for r in rows if r["error"]]
    diverged = sum(1 for r in rows if r["diverged"])
    print(f"{len(rows)} runs of {args.trials} trials: {diverged} diverged, {len(failed)} failed")
    for r in failed[:5]:
        point = ", ".join(f"{k}={r[k]!r}" for k in table.swept)
        print(f"  failed: {point}: {r['error']}")
    print(f"wrote {out / 'sweep.csv'}, {', '.join(paths)}")
    return 0


def _version() -> str:
    from neuroadaptive import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for tests and documentation)."""
    p = argparse.ArgumentParser(prog="neuroadaptive",
                                description="Multirate neural-adaptive control with hashed CMACs")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True)
    d = sub.add_parser("demo", help="a short CMAC learning demo printing its error as it learns")
    d.add_argument("--layers", type=int, default=32)
    d.add_argument("--memory", type=int, default=4096)
    d.add_argument("--epochs", type=int, default=8)
    d.add_argument("--samples", type=int, default=500)
    d.add_argument("--seed", type=int, default=0)
    d.set_defaults(func=_demo)
    r = sub.add_parser("run", help="run one of the paper's experiments on the simulated robot")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--experiment", type=int, default=4, help="Table 5 row (1-4)")
    g.add_argument("--baseline", choices=("backstepping", "pid_tuned", "pid_pretuned"))
    r.add_argument("--trials", type=int, default=20)
    r.add_argument("--plant", default=None, metavar="NAME",
                   help="a named plant of neuroadaptive.paper.PLANTS (default: the default plant)")
    r.add_argument("--variant", choices=("as_stated", "learning", "robust"),
                   help="a named variant of the experiment (neuroadaptive.paper.VARIANTS)")
    r.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="change an ExperimentConfig field, e.g. --set nu=0.001")
    r.add_argument("--out", help="save the result (JSON) here")
    r.add_argument("--checkpoint", metavar="PATH",
                   help="checkpoint the run here and resume from it (a killed run resumes)")
    r.add_argument("--checkpoint-every", type=int, default=10, metavar="K",
                   help="trials between checkpoints (default 10)")
    r.add_argument("--json", action="store_true", help="print the result as JSON")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_run)
    rp = sub.add_parser("reproduce", help="run every analysis and experiment of the paper and "
                        "write DIR/report.md, DIR/results.json and figures")
    rp.add_argument("--out", required=True, metavar="DIR")
    rp.add_argument("--trials", type=int, default=150, help="trials per network experiment")
    rp.add_argument("--experiments", default="", help="Table 5 rows, e.g. 2,4 (default: all)")
    rp.add_argument("--plants", default="", metavar="A,B",
                    help="named plants (default: the default plant, then 'calibrated')")
    rp.add_argument("--quiet", action="store_true")
    rp.set_defaults(func=_reproduce)
    i = sub.add_parser("identify", help="identify a plant structure against every measurement "
                       "the paper reports of the robot (docs/paper.md D20)")
    i.add_argument("--structure", required=True,
                   help="one of neuroadaptive.identification.STRUCTURES")
    i.add_argument("--out", required=True, metavar="DIR")
    i.add_argument("--screen", type=int, default=1024,
                   help="Sobol points screened by Fig. 3 alone")
    i.add_argument("--samples", type=int, default=64, help="points evaluated on everything")
    i.add_argument("--starts", type=int, default=2, help="Nelder-Mead starts")
    i.add_argument("--evaluations", type=int, default=100, help="evaluations per start")
    i.add_argument("--seed", type=int, default=0)
    i.add_argument("--exclude", action="append", default=[], metavar="TEXT",
                   help="leave out of the objective every measurement whose name contains "
                        "TEXT (e.g. 'Ku1'); repeatable")
    i.add_argument("--quiet", action="store_true", help="no progress bar")
    i.set_defaults(func=_identify)

    t = sub.add_parser("table3", help="Table 3: lambda_min(L) (eq. 41) beside the paper's values")
    t.add_argument("--json", action="store_true", help="print the table as JSON")
    t.add_argument("--payloads", type=_number, nargs="+", default=[0, 0.5, 1], metavar="KG")
    t.add_argument("--frequencies", type=_number, nargs="+", default=[25, 50, 100, 200],
                   metavar="HZ")
    t.add_argument("--case", choices=("identical", "differing"), default="identical",
                   help="section 3.4.1 (identical stiffness) or 3.4.2 (differing)")
    t.add_argument("--payload-inertia", type=float, default=0.0, metavar="KGM2",
                   help="payload inertia about its centre (default 0: a point mass)")
    t.add_argument("--gamma", type=float, default=0.2)
    t.add_argument("--nu", type=float, default=2.0)
    t.add_argument("--phi-norm", type=float, default=0.1)
    t.add_argument("--theta2", type=float, default=0.0, help="rad (the paper: 0)")
    t.add_argument("--points", type=int, default=181,
                   help="theta2 grid points in [0, pi] for the infimum of eq. (42)")
    t.set_defaults(func=_table3)
    w = sub.add_parser("sweep", help="run a parameter sweep on Dask; CSV and trade-off plots")
    w.add_argument("--param", action="append", default=[], metavar="FIELD=V1,V2,...",
                   help="a swept ExperimentConfig field and its values (int, float, true/false, "
                        "[list] or text; repeat a field to add values, e.g. layers=fit)")
    w.add_argument("--samples", type=int, default=0,
                   help="Monte Carlo samples per grid point (the UNCERTAIN parameters)")
    w.add_argument("--seed", type=int, default=0, help="Monte Carlo seed")
    w.add_argument("--trials", type=int, default=150)
    w.add_argument("--base", default="experiment4",
                   help="experiment1-4 or a baseline (backstepping, pid_tuned, pid_pretuned)")
    w.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="change a field of the base configuration")
    w.add_argument("--out", required=True, metavar="DIR",
                   help="writes DIR/sweep.csv (resumable) and DIR/tradeoff_*.png")
    w.add_argument("--scheduler", metavar="ADDRESS",
                   help="a Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    w.add_argument("--timeout", type=float, default=30.0, help="seconds to reach --scheduler")
    w.add_argument("--workers", type=int, default=None,
                   help="local cluster size (default: one process per core)")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=_sweep)
    lr = sub.add_parser("longrun", help="thousands of trials of every robust modification: "
                        "DIR/longrun.md, longrun.json and figures (resumable)")
    lr.add_argument("--out", required=True, metavar="DIR")
    lr.add_argument("--trials", type=int, default=2000, help="trials per run (--tune: 1000)")
    lr.add_argument("--draws", type=int, default=20, help="Monte Carlo draws (0: none)")
    lr.add_argument("--mc-trials", type=int, default=1000, help="trials per Monte Carlo draw")
    lr.add_argument("--seed", type=int, default=0, help="Monte Carlo seed")
    lr.add_argument("--tune", action="store_true",
                    help="run the tuning sweep behind paper.ROBUST instead (writes tune.json)")
    lr.add_argument("--tune-preset", action="store_true",
                    help="measure the learning-rate candidates side by side on plants drawn "
                         "with longrun.TUNING_SEED (--draws plants, 150 trials; writes "
                         "tune_preset.json): the procedure behind paper.ROBUST's rate")
    from neuroadaptive.longrun import CANDIDATE_SETS
    lr.add_argument("--candidates", choices=tuple(CANDIDATE_SETS), default="preset",
                    help="with --tune-preset: the round of longrun.CANDIDATE_SETS to run "
                         "(its candidates on plants drawn with its own seed): the rate "
                         "(preset), its norms (rates), the filter cutoff (filters), kappa at "
                         "it (kappa), then the rate's norm, gamma, step, epsilon, bound and "
                         "cutoff rechecked there (preset-rates, preset-gamma, preset-step, "
                         "preset-epsilon, preset-bound, preset-filters), the network's own "
                         "filter (network-filters), the error the torque outputs learn "
                         "from (link-error), the period's mean error (mean-error), "
                         "epsilon under it (mean-epsilon) and the rate's norm from the "
                         "period's RMS error (mean-rms, and its near tie over 1000 trials: "
                         "mean-rms-tie)")
    lr.add_argument("--test", choices=("learns", "strict"), default="learns",
                    help="with --tune-preset: count a run that learns (the rule behind the "
                         "preset's rate), or (strict) one that learns and lasts (the rule "
                         "behind its filter cutoff, kappa and step)")
    lr.add_argument("--preset-trials", type=int, default=150,
                    help="with --tune-preset: trials per run (the strict test judges the "
                         "lasting over all of them)")
    lr.add_argument("--scheduler", metavar="ADDRESS",
                    help="a Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)")
    lr.add_argument("--timeout", type=float, default=30.0, help="seconds to reach --scheduler")
    lr.add_argument("--quiet", action="store_true", help="no progress bar")
    lr.set_defaults(func=_longrun)
    rl = sub.add_parser("rl", help="the CMAC beside a residual PPO policy, per trial of "
                        "experience: DIR/rl.md, rl.json, rl.png (extra [rl])")
    rl.add_argument("--out", required=True, metavar="DIR")
    rl.add_argument("--budget-trials", type=int, default=300,
                    help="20 s trials of experience per learner (default 300)")
    rl.add_argument("--plants", default="",
                    help="names of neuroadaptive.paper.PLANTS, e.g. calibrated (default: all)")
    rl.add_argument("--seed", type=int, default=0, help="PPO's seed")
    rl.add_argument("--quiet", action="store_true", help="no progress bar")
    rl.set_defaults(func=_rl)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `neuroadaptive` command."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except BrokenPipeError:  # e.g. `neuroadaptive table3 | head`: the reader left; not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, OSError) as e:
        print(f"neuroadaptive: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
