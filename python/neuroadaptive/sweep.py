"""Parameter sweeps and Monte Carlo maps of closed-loop experiments, run on Dask
(docs/architecture.md#sweeps-and-monte-carlo).

`sweep(base, grid={field: values, ...}, trials=...)` runs `base.replace(**point)` for every
combination of the grid values (itertools.product, in the grid's order) and returns a
`SweepTable` with one row per run. With `samples=N`, every grid point is run N times with the
uncertain parameters (`UNCERTAIN`, or `distributions=`) drawn from their distributions.

Execution: each run is one call of the module-level worker `run_config(config_dict, trials)`,
submitted to a `concurrent.futures.Executor`. By default a local Dask cluster of one worker
thread per core (the core releases the GIL), started by the first sweep and reused by every
later one in the process (closed at exit); `executor=` takes any executor, e.g.
`distributed.Client("tcp://scheduler:8786").get_executor()` for a cluster of many machines
(every worker needs `neuroadaptive` installed). Without Dask (`pip install neuroadaptive[dask]`)
a `ProcessPoolExecutor`. Rows stream back as runs finish; a run that fails is a row with its
`error`, and the sweep goes on. `known=` gives the results of some points (or Futures of them,
runs still going elsewhere), which then do not run again.

Resuming: with `out=`, each finished row is appended to a CSV at once (and flushed). `out` is a
CSV file when it ends in ".csv", otherwise a directory (created) holding `sweep.csv`. A sweep
started again with the same `out` reads the rows there and runs only the missing ones; a row is
identified by its swept values, its Monte Carlo sample and the Monte Carlo seed. Rows with an
error, and rows cut short by a crash, are dropped from the file and run again. A file written by
a different sweep (other base configuration, trial count or distributions: the `sweep_id`
column) is an error rather than a silent mix.
"""

from __future__ import annotations

import atexit
import csv
import dataclasses
import hashlib
import io
import itertools
import json
import logging
import math
import os
import tempfile
import time
import warnings
import zlib
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np

from neuroadaptive._progress import Progress
from neuroadaptive.experiment import (
    DEFAULT_TOLERANCE,
    DEFAULT_WINDOW,
    ExperimentConfig,
    Result,
    run,
    trials_to_converge,
)

__all__ = ["CURVE_COLUMNS", "DEFAULT_TOLERANCE", "DEFAULT_WINDOW", "DISTRIBUTION_KINDS",
           "METRIC_COLUMNS",
           "UNCERTAIN", "SweepTable", "apply_draw", "consistent_friction", "draw", "grid_configs",
           "result_metrics", "run_config",
           "sweep", "tradeoff_figure",
           "trials_to_converge"]

#: Relative band of `trials_to_converge` around the final RMS.
#: Trials the RMS must stay inside the band, at least, to count as converged.

#: Distribution kinds of `distributions={field: (kind, a, b)}`:
#: "uniform" U(a, b); "relative" base * (1 + U(a, b)); "normal" N(mean a, sd b);
#: "loguniform" exp(U(ln a, ln b)). Pair fields (one value per joint) draw each joint
#: independently.
DISTRIBUTION_KINDS = ("uniform", "relative", "normal", "loguniform")

#: The default Monte Carlo set: what the paper leaves uncertain
#: (docs/paper.md#d1-natural-frequencies-and-the-payload-inertia,
#: docs/paper.md#d20-the-identification, docs/paper.md#d7-the-velocity-filter), wide enough to
#: hold both named plants (`neuroadaptive.paper.PLANTS`).
UNCERTAIN: dict[str, tuple[str, float, float]] = {
    # Table 1's spring stiffness, +-10 % on each joint independently
    "stiffness": ("relative", -0.10, 0.10),
    # an unknown payload, 0-1 kg (the paper's is 0.54 kg)
    "payload": ("uniform", 0.0, 1.0),
    # rotor friction, not given (docs/paper.md#d20-the-identification), per joint: viscous up
    # to beyond the sister robot's 4.0 N m s/rad, Coulomb up to 0.3 N m (the identified plant
    # has 0.24 on joint 2; a base with static friction keeps its rotors sticking)
    "rotor_viscous": ("uniform", 0.0, 5.0),
    "rotor_coulomb": ("uniform", 0.0, 0.3),
    # the breakaway level (never below the Coulomb level: `consistent_friction`), the drives' torque
    # gain around the identified 0.73 and 0.66 and the nominal 1
    # (docs/paper.md#d19-the-drive-and-the-other-plant-elements)
    "rotor_static": ("uniform", 0.0, 0.3),
    "torque_gain": ("uniform", 0.6, 1.1),
    # velocity-filter cutoff between the formula's 25 pi rad/s and the text's 25 Hz = 50 pi rad/s
    "filter_omega_f": ("uniform", 25.0 * math.pi, 50.0 * math.pi),
}

#: Columns every row has after the swept and drawn fields, in CSV order.
METRIC_COLUMNS = ("layers_used", "trials", "final_rms_deg", "trials_to_converge", "diverged",
                  "diverged_trial", "max_weight", "best_rms_deg", "best_trial",
                  "final_over_best", "trend", "weight_growth", "wall_s", "error")
#: With `sweep(..., curves=True)`: the RMS (deg) and max |w| of every trial, as JSON lists.
CURVE_COLUMNS = ("rms_curve", "weight_curve")
_KEY_COLUMNS = ("sample", "mc_seed")
_ID_COLUMN = "sweep_id"
_FIELDS = tuple(f.name for f in dataclasses.fields(ExperimentConfig))


def row_checkpoint(checkpoint_dir: str | os.PathLike[str], config: dict[str, Any],
                   trials: int) -> Path:
    """Where `run_config` checkpoints the row of `config` and `trials`: a file in
    `checkpoint_dir` named by the hash of both."""
    text = json.dumps({"config": config, "trials": trials}, sort_keys=True, default=str)
    return Path(checkpoint_dir) / f"{hashlib.sha256(text.encode()).hexdigest()[:16]}.ckpt"


def result_metrics(result: Result, curves: bool = False) -> dict[str, Any]:
    """The sweep row's metrics of one run's `Result`: every `METRIC_COLUMNS` entry (and
    `CURVE_COLUMNS` with `curves`), `wall_s` and `error` None (the run's time is its runner's
    to measure). What `run_config` reports of its own run, and `sweep(known=...)` of a result
    it is given."""
    row = _empty_row(curves)
    drift = result.drift
    row.update(
        layers_used=int(result.layers), trials=int(result.trials),
        final_rms_deg=result.final_rms_deg,
        trials_to_converge=trials_to_converge(result.rms_deg, diverged=result.diverged),
        diverged=bool(result.diverged),
        diverged_trial=int(result.diverged_at[1]) + 1 if result.diverged_at else None,
        max_weight=float(np.max(result.max_weight)) if result.max_weight.size else None,
        best_rms_deg=drift["best_rms_deg"], best_trial=drift["best_trial"],
        final_over_best=drift["final_over_best"], trend=drift["trend"],
        weight_growth=drift["weight_growth"],
    )
    if curves:
        row.update(rms_curve=[float(v) for v in result.rms_deg],
                   weight_curve=[float(v) for v in result.max_weight])
    return row


def _empty_row(curves: bool) -> dict[str, Any]:
    """Every metric column of a row, None."""
    return dict.fromkeys(METRIC_COLUMNS + (CURVE_COLUMNS if curves else ()))


def _error_text(e: BaseException) -> str:
    """A failed run's `error` cell: the exception's type and message on one line."""
    return f"{type(e).__name__}: {e}".replace("\n", " ")


def run_config(config: dict[str, Any], trials: int, curves: bool = False,
               checkpoint_dir: str | os.PathLike[str] | None = None,
               checkpoint_every: int = 50) -> dict[str, Any]:
    """The sweep's worker: one `run` of `ExperimentConfig.from_dict(config)`, summarised as a
    plain dict of `METRIC_COLUMNS` (and `CURVE_COLUMNS` with `curves`; `result_metrics`).
    Every exception (an invalid configuration too) ends up in the row's `error` field; nothing
    is raised. Module-level and plain data in and out, so any executor can ship it.

    With `checkpoint_dir` the run checkpoints every `checkpoint_every` trials to
    `row_checkpoint(checkpoint_dir, config, trials)` and resumes from it, so a long row killed
    midway resumes inside the row; the checkpoint is removed once the row is done."""
    t0 = time.perf_counter()
    row = _empty_row(curves)
    ckpt = None
    try:
        if checkpoint_dir is not None:
            ckpt = row_checkpoint(checkpoint_dir, config, trials)
            ckpt.parent.mkdir(parents=True, exist_ok=True)
            res = run(ExperimentConfig.from_dict(config), trials, checkpoint=ckpt,
                      checkpoint_every=checkpoint_every)
        else:
            res = run(ExperimentConfig.from_dict(config), trials)
        row = result_metrics(res, curves)
        if ckpt is not None:
            ckpt.unlink(missing_ok=True)
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # noqa: B036 - pyo3's PanicException derives from BaseException
        row["error"] = _error_text(e)
    row["wall_s"] = time.perf_counter() - t0
    return row


def draw(distributions: Mapping[str, tuple[str, float, float]], base: ExperimentConfig,
         seed: int, sample: int) -> dict[str, Any]:
    """Monte Carlo sample `sample` of the uncertain fields: {field: value}.

    Each field has its own stream, `default_rng(SeedSequence([seed, sample, crc32(field)]))`,
    so a draw depends on nothing else: not on the execution order or the executor, not on which
    other fields are drawn, and not on the grid point (sample s is the same plant at every grid
    point: common random numbers, so grid points compare without the noise of different plants).
    """
    base_values = base.to_dict(full=True)
    out: dict[str, Any] = {}
    for name in sorted(distributions):
        kind, a, b = _distribution(name, distributions[name], base_values)
        rng = np.random.default_rng(np.random.SeedSequence(
            [seed, sample, zlib.crc32(name.encode())]))
        ref = base_values[name]
        n = len(ref) if isinstance(ref, list) else 1
        if kind == "uniform":
            vals = rng.uniform(a, b, n)
        elif kind == "relative":
            vals = np.asarray(ref if isinstance(ref, list) else [ref], float) * (
                1.0 + rng.uniform(a, b, n))
        elif kind == "normal":
            vals = rng.normal(a, b, n)
        else:
            vals = np.exp(rng.uniform(math.log(a), math.log(b), n))
        out[name] = [float(v) for v in vals] if isinstance(ref, list) else float(vals[0])
    return out


def consistent_friction(config: dict[str, Any]) -> dict[str, Any]:
    """`config` (a full field dict) with each rotor's static (breakaway) level never below its
    Coulomb level: where the two were set or drawn apart and the static level is nonzero but
    lower, it becomes the Coulomb level (the rotor still sticks, with no Stribeck peak). With
    UNCERTAIN's two uniform draws the static level is then the larger of two uniforms."""
    fixed = [max(s, c) if s else s for s, c in zip(config["rotor_static"],
                                                    config["rotor_coulomb"], strict=True)]
    return {**config, "rotor_static": fixed}


def apply_draw(base: ExperimentConfig, drawn: Mapping[str, Any]) -> ExperimentConfig:
    """`base` with the Monte Carlo draw `drawn` (from `draw`) applied, its friction made
    consistent (`consistent_friction`)."""
    return ExperimentConfig.from_dict(consistent_friction(
        {**base.to_dict(full=True), **{k: _plain(v) for k, v in drawn.items()}}))


def _distribution(name: str, spec: Any, base_values: dict[str, Any]) -> tuple[str, float, float]:
    if name not in base_values:
        raise ValueError(f"distributions: unknown ExperimentConfig field {name!r}")
    ref = base_values[name]
    numeric = (isinstance(ref, float) or (isinstance(ref, list) and len(ref) == 2
               and all(isinstance(v, float) for v in ref)))
    if not numeric:
        raise ValueError(f"distributions: {name} is not a float or a pair of floats")
    try:
        kind, a, b = spec
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        raise ValueError(f"distributions: {name} must be (kind, a, b), got {spec!r}") from None
    if kind not in DISTRIBUTION_KINDS:
        raise ValueError(f"distributions: {name}: kind must be one of "
                         f"{', '.join(map(repr, DISTRIBUTION_KINDS))}, got {kind!r}")
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"distributions: {name}: bounds must be finite, got {a!r}, {b!r}")
    if kind in ("uniform", "relative", "loguniform") and not a <= b:
        raise ValueError(f"distributions: {name}: need a <= b, got {a!r}, {b!r}")
    if kind == "loguniform" and a <= 0:
        raise ValueError(f"distributions: {name}: loguniform needs a > 0, got {a!r}")
    if kind == "normal" and b < 0:
        raise ValueError(f"distributions: {name}: the standard deviation must be >= 0, got {b!r}")
    return kind, a, b


def _cell(v: Any) -> str:
    """A value as CSV text: exact float repr, JSON for lists, empty for None."""
    if v is None:
        return ""
    if isinstance(v, tuple | list):
        return json.dumps([_plain(x) for x in v])
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _plain(v: Any) -> Any:
    return [_plain(x) for x in v] if isinstance(v, tuple | list) else v


def _parse_cell(text: str) -> Any:
    """The inverse of `_cell` for values whose type is not known in advance."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


_METRIC_TYPES: dict[str, Any] = {
    "layers_used": int, "trials": int, "final_rms_deg": float, "trials_to_converge": int,
    "diverged": bool, "diverged_trial": int, "max_weight": float, "best_rms_deg": float,
    "best_trial": int, "final_over_best": float, "trend": float, "weight_growth": float,
    "wall_s": float, "error": str, "rms_curve": json.loads, "weight_curve": json.loads}


def _parse_metric(name: str, text: str) -> Any:
    if text == "":
        return None
    kind = _METRIC_TYPES[name]
    if kind is bool:
        if text not in ("True", "False"):
            raise ValueError(text)
        return text == "True"
    return kind(text)


class SweepTable:
    """The rows of a sweep, one per run, in grid order (then Monte Carlo sample).

    Columns: the swept fields; with Monte Carlo, `sample`, `mc_seed` and the drawn fields; then
    `METRIC_COLUMNS`: `layers_used` (resolved, for `layers="fit"`), `trials` (completed),
    `final_rms_deg` (the last completed trial's RMS, deg), `trials_to_converge` (see
    `trials_to_converge`), `diverged`, `diverged_trial` (1-based), `max_weight` (max |w| over
    the run), `best_rms_deg`, `best_trial`, `final_over_best`, `trend`, `weight_growth` (the
    drift summary, `neuroadaptive.experiment.drift_summary`), `wall_s` (the worker's wall
    time), `error` (None, or the exception's message); with `curves=True`, `CURVE_COLUMNS`.
    """

    def __init__(self, rows: Sequence[dict[str, Any]], columns: Sequence[str],
                 swept: Sequence[str] = (), drawn: Sequence[str] = ()) -> None:
        self.columns = tuple(columns)
        self.swept = tuple(swept)
        self.drawn = tuple(drawn)
        self._rows = [{c: r.get(c) for c in self.columns} for r in rows]

    @classmethod
    def from_csv(cls, path: str | os.PathLike[str]) -> SweepTable:
        """Reads a CSV written by `to_csv` or streamed by `sweep(out=...)` (file order)."""
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader, None)
            lines = list(reader)
        if header is None or "sample" not in header or "layers_used" not in header:
            raise ValueError(f"{path}: not a sweep table (no sample/layers_used columns)")
        i, j = header.index("sample"), header.index("layers_used")
        swept, drawn = header[:i], header[i + len(_KEY_COLUMNS):j]
        rows = []
        for line in lines:
            if len(line) != len(header):
                continue  # cut short by a crash
            text = dict(zip(header, line, strict=True))
            row = {c: _parse_cell(text[c]) for c in (*swept, *drawn)}
            if _ID_COLUMN in text:
                row[_ID_COLUMN] = text[_ID_COLUMN]
            try:
                for c in _KEY_COLUMNS:
                    row[c] = int(text[c]) if text.get(c) else None
                row.update({m: _parse_metric(m, text[m])
                            for m in METRIC_COLUMNS + CURVE_COLUMNS if m in text})
            except ValueError:
                continue
            rows.append(row)
        return cls(rows, header, swept, drawn)

    def records(self) -> list[dict[str, Any]]:
        """The rows as dicts (copies)."""
        return [dict(r) for r in self._rows]

    def column(self, name: str) -> list[Any]:
        """One column's values."""
        if name not in self.columns:
            raise ValueError(f"column: no column {name!r}; have {', '.join(self.columns)}")
        return [r[name] for r in self._rows]

    def failed(self) -> list[dict[str, Any]]:
        """The rows whose run raised."""
        return [dict(r) for r in self._rows if r.get("error")]

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Writes the table as CSV (the format `out=` streams; floats round-trip exactly)."""
        Path(path).write_text(_csv_text(self.columns, self._rows), newline="")

    def to_pandas(self) -> Any:
        """A `pandas.DataFrame` of the rows (needs pandas)."""
        import pandas as pd  # type: ignore[import-untyped]

        return pd.DataFrame(self.records(), columns=list(self.columns))

    def __len__(self) -> int:
        return len(self._rows)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.records())

    def __repr__(self) -> str:
        bad = sum(1 for r in self._rows if r.get("error"))
        div = sum(1 for r in self._rows if r.get("diverged"))
        return (f"SweepTable({len(self)} rows over {', '.join(self.swept) or 'no fields'}; "
                f"{div} diverged, {bad} failed)")


def _csv_text(columns: Sequence[str], rows: Sequence[dict[str, Any]], header: bool = True) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    if header:
        w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


@dataclasses.dataclass(frozen=True)
class _Job:
    """One run: its position, key and configuration."""

    order: int
    values: dict[str, Any]
    sample: int | None
    drawn: dict[str, Any]
    config: dict[str, Any]

    def key(self, swept: Sequence[str], mc_seed: int | None) -> tuple[str, ...]:
        return (*(_cell(self.values[f]) for f in swept), _cell(self.sample), _cell(mc_seed))


def _coerce(base: dict[str, Any], name: str, value: Any) -> Any:
    """Grid values in the field's own type where it is unambiguous (25 -> 25.0 for a float
    field), so equal configurations have equal keys."""
    if isinstance(base[name], float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return tuple(value) if isinstance(value, list) else value


def _points(base_dict: dict[str, Any], grid: Mapping[str, Sequence[Any]],
            points: Sequence[Mapping[str, Any]] | None) -> list[dict[str, Any]]:
    """The swept values of every run: the product of `grid`, or the explicit `points` (each
    completed with the base values of the fields it leaves out), coerced, duplicates dropped
    (the first kept)."""
    if points is not None:
        names = list(dict.fromkeys(k for p in points for k in p))
        seen_points: dict[str, dict[str, Any]] = {}
        for p in points:
            vals = {n: _coerce(base_dict, n, p[n] if n in p else base_dict[n]) for n in names}
            seen_points.setdefault(json.dumps([_cell(v) for v in vals.values()]), vals)
        return list(seen_points.values())
    names = list(grid)
    values = []
    for n in names:
        seen: dict[str, Any] = {}
        for v in grid[n]:
            c = _coerce(base_dict, n, v)
            seen.setdefault(_cell(c), c)
        values.append(list(seen.values()))
    return [dict(zip(names, p, strict=True)) for p in itertools.product(*values)]


def _jobs(base: ExperimentConfig, grid: Mapping[str, Sequence[Any]], samples: int,
          seed: int, dists: Mapping[str, tuple[str, float, float]],
          points: Sequence[Mapping[str, Any]] | None = None) -> list[_Job]:
    base_dict = base.to_dict(full=True)
    draws = [draw(dists, base, seed, s) for s in range(samples)] if samples else [{}]
    jobs: list[_Job] = []
    for vals in _points(base_dict, grid, points):
        for s, drawn in enumerate(draws):
            config = consistent_friction(
                {**base_dict, **{k: _plain(v) for k, v in vals.items()}, **drawn})
            ran = {k: config[k] for k in drawn}  # the values that run, friction made consistent
            jobs.append(_Job(len(jobs), vals, s if samples else None, ran, config))
    return jobs


def _grid(grid: Mapping[str, Sequence[Any]] | None,
          points: Sequence[Mapping[str, Any]] | None) -> dict[str, Sequence[Any]]:
    """The swept fields and their values of `grid` or of `points`, checked."""
    out: dict[str, Sequence[Any]] = dict(grid or {})
    if points is not None:
        if out:
            raise ValueError("points: give either grid or points, not both")
        if isinstance(points, Mapping) or not points or not all(
                isinstance(p, Mapping) for p in points):
            raise ValueError(f"points: must be a non-empty list of {{field: value}} dicts, "
                             f"got {points!r}")
        out = {k: [p[k] for p in points if k in p] for p in points for k in p}
    unknown = sorted(set(out) - set(_FIELDS))
    if unknown:
        raise ValueError(f"grid: unknown ExperimentConfig field(s): {', '.join(unknown)}")
    for name, vals in out.items():
        if isinstance(vals, str | bytes) or not isinstance(vals, Sequence) or not vals:
            raise ValueError(f"grid: {name} needs a non-empty list of values, got {vals!r}")
    return out


def grid_configs(base_config: ExperimentConfig, grid: Mapping[str, Sequence[Any]] | None = None,
                 *, points: Sequence[Mapping[str, Any]] | None = None,
                 ) -> dict[tuple[Any, ...], ExperimentConfig]:
    """The configuration each point of `sweep(base_config, grid)` (or of `points=`) runs, in
    the table's order, by the point's key in `sweep(known=...)`: the tuple of its swept values
    in the order of the grid's fields (a float field's values as floats, lists as tuples).
    A point whose configuration is invalid (an error row in the sweep) raises ValueError."""
    if not isinstance(base_config, ExperimentConfig):
        raise ValueError(f"base_config: must be an ExperimentConfig, got {type(base_config)}")
    grid = _grid(grid, points)
    return {tuple(job.values[f] for f in grid): ExperimentConfig.from_dict(job.config)
            for job in _jobs(base_config, grid, 0, 0, {}, points)}


def _known(known: Mapping[tuple[Any, ...], Result | Future[Any]] | None, jobs: Sequence[_Job],
           swept: Sequence[str], base: ExperimentConfig, trials: int,
           samples: int) -> dict[int, Result | Future[Any]]:
    """`known` by the order of its jobs, checked: every key a point of the sweep, every value
    a Result (of that point's configuration and trials: `_stand_in`) or a Future."""
    if known is None:
        return {}
    if not isinstance(known, Mapping):
        raise ValueError(f"known: must be a mapping {{point: Result or Future}}, got "
                         f"{type(known).__name__}")
    if known and samples:
        raise ValueError("known: results stand in for the runs of the grid points themselves, "
                         "not for Monte Carlo samples of them (samples > 0)")
    base_dict = base.to_dict(full=True)
    by_point = {tuple(_cell(job.values[f]) for f in swept): job for job in jobs}
    out: dict[int, Result | Future[Any]] = {}
    for point, given in known.items():
        if not isinstance(point, tuple) or len(point) != len(swept):
            raise ValueError(f"known: a point is the tuple of its values of "
                             f"({', '.join(swept)}), got {point!r}")
        job = by_point.get(tuple(_cell(_coerce(base_dict, f, v))
                                 for f, v in zip(swept, point, strict=True)))
        if job is None:
            raise ValueError(f"known: {point!r} is not a point of this sweep")
        if isinstance(given, Result):
            _stand_in(given, job, trials)  # a wrong result fails now, before any run
        elif not isinstance(given, Future):
            raise ValueError(f"known: {point!r}: must be a Result or a concurrent.futures."
                             f"Future of one, got {type(given).__name__}")
        out[job.order] = given
    return out


def _stand_in(result: Any, job: _Job, trials: int) -> Result:
    """`result` as the run of `job`: checked to be of its configuration (the name aside) and
    asked for at least `trials` trials; a longer run gives its first `trials` (`Result.head`,
    the same bits as a run of that length)."""
    where = f"known: {tuple(job.values.values())!r}"
    if not isinstance(result, Result):
        raise ValueError(f"{where}: the Future's value must be a Result, got "
                         f"{type(result).__name__}")
    cfg = ExperimentConfig.from_dict(job.config)
    if result.config.replace(name=cfg.name) != cfg:
        differ = [f for f in _FIELDS
                  if f != "name" and getattr(result.config, f) != getattr(cfg, f)]
        raise ValueError(f"{where}: the result is of another configuration "
                         f"({', '.join(differ)} differ from the point's)")
    if result.trials_requested < trials:
        raise ValueError(f"{where}: the result was asked for {result.trials_requested} trials, "
                         f"the sweep runs {trials}")
    return result if result.trials_requested == trials else result.head(trials)


def _known_metrics(fut: Future[Any], job: _Job, trials: int, curves: bool) -> dict[str, Any]:
    """The row metrics of a known Future: its Result's, or an error row if it raised (as a run
    that fails in `run_config`)."""
    try:
        result = fut.result()
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as e:  # noqa: B036 - pyo3's PanicException derives from BaseException
        row = _empty_row(curves)
        row["error"] = _error_text(e)
        return row
    return result_metrics(_stand_in(result, job, trials), curves)


#: Options that are off at a value other than None, with that value (`_sweep_id`).
_OPTIONS_OFF: dict[str, Any] = {"mean_error": False, "rms_norm": False}


def _sweep_id(base: ExperimentConfig, swept: Sequence[str], trials: int,
              dists: Mapping[str, Any]) -> str:
    """A fingerprint of everything that makes a row besides its key. A field at None (an
    option left off, such as the network's own filter) or an option at its default
    (`_OPTIONS_OFF`) is left out, so the sweeps written before the field existed resume as
    before."""
    cfg = {k: v for k, v in base.to_dict().items()
           if k not in swept and k not in dists and k not in ("name", "notes") and v is not None
           and not (k in _OPTIONS_OFF and v == _OPTIONS_OFF[k])}
    text = json.dumps({"base": cfg, "trials": trials,
                       "distributions": {k: list(v) for k, v in sorted(dists.items())}},
                      sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def _csv_path(out: str | os.PathLike[str]) -> Path:
    p = Path(out)
    if p.suffix.lower() == ".csv":
        p.parent.mkdir(parents=True, exist_ok=True)
        return p
    p.mkdir(parents=True, exist_ok=True)
    return p / "sweep.csv"


def _read_existing(path: Path, columns: Sequence[str], sweep_id: str, swept: Sequence[str],
                   metric_columns: Sequence[str]) -> dict[tuple[str, ...], dict[str, Any]]:
    """The finished rows of an earlier run of this sweep, by key; rewrites the file without its
    failed or truncated rows."""
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        lines = list(reader)
    if header is None:
        path.write_text(_csv_text(columns, []), newline="")
        return {}
    if tuple(header) != tuple(columns):
        raise ValueError(f"out: {path} has the columns {','.join(header)}, this sweep writes "
                         f"{','.join(columns)}; choose another out")
    done: dict[tuple[str, ...], dict[str, Any]] = {}
    keep: list[list[str]] = []
    nkey = len(swept) + len(_KEY_COLUMNS)
    for line in lines:
        if len(line) != len(columns):
            continue  # cut short by a crash
        text = dict(zip(columns, line, strict=True))
        if text[_ID_COLUMN] != sweep_id:
            raise ValueError(f"out: {path} holds rows of another sweep (sweep_id "
                             f"{text[_ID_COLUMN]}, this one {sweep_id}: the base configuration, "
                             f"trials or distributions differ); choose another out")
        try:
            metrics = {m: _parse_metric(m, text[m]) for m in metric_columns}
        except ValueError:
            continue
        if metrics["error"]:
            continue  # run again
        done[tuple(line[:nkey])] = metrics
        keep.append(line)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            csv.writer(fh, lineterminator="\n").writerows([header, *keep])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return done


#: The cost of one network update under each robust modification relative to the fused delta
#: rule with sigma-modification: the network's share of a 20 s trial of experiment 4 (50 Hz,
#: m = 400), measured on the 2-core development machine (2026-12-16). Only the order in which
#: a sweep submits its runs depends on it.
_UPDATE_COST = {"sigma": 1.0, "e_mod": 1.8, "deadzone": 1.8, "projection": 2.4,
                "output_smoothing": 2.9, "smoothing": 4.6}


def _work(config: dict[str, Any]) -> float:
    """What orders the submissions: network cycles per second times layers (a fitted network
    counts as the paper's 400 layers) times the update's relative cost (`_UPDATE_COST`; an
    integrated rule at least 2, the general path); the fast loop costs every run the same."""
    layers = config.get("layers")
    m = layers if isinstance(layers, int) and not isinstance(layers, bool) else 400
    freq = config.get("frequency_hz")
    hz = float(freq) if isinstance(freq, int | float) else 50.0
    cost = _UPDATE_COST.get(str(config.get("robust", "sigma")), 2.0)
    if config.get("update", "delta") != "delta":
        cost = max(cost, 2.0)
    return hz * m * cost


# The process-wide local clusters, by worker count: started by the first sweep that needs one,
# reused by every later call (warm: no start-up, nothing to import), closed at exit.
_CLUSTERS: dict[int, tuple[Any, Any]] = {}

#: The in-process cluster's monitoring, slowed or off. Its tasks are runs of seconds spent in
#: the core with the GIL released, which the worker's stack profiler (every 10 ms), the event
#: loop's blocked-loop tick (20 ms), the memory monitor (100 ms) and the system monitor
#: (500 ms) only sample; with them at Dask's defaults the cluster's IO-loop thread used about
#: 3.6 s of CPU over two 8-run sweeps of 13-14 s each (13 % of one core, taken from the runs),
#: with these 0.4 s. A user who wants them passes a `distributed.Client` of their own.
_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    # One task at a time per worker thread, as a process pool hands them out: a task queued
    # early on one worker can leave the other idle at the sweep's end.
    "distributed.scheduler.worker-saturation": 1.0,
}


def _close_clusters() -> None:
    while _CLUSTERS:
        _, (client, cluster) = _CLUSTERS.popitem()
        client.close()
        cluster.close()


def _default_executor(workers: int | None) -> tuple[Executor, list[Any]]:
    """The process-wide local Dask cluster's executor (`workers` worker threads, default one
    per core, one thread each, no dashboard; started once, reused, closed at exit), or a
    ProcessPoolExecutor without Dask; and what the caller closes afterwards (nothing for the
    shared cluster). The workers are threads of this process: a run spends its time in the
    core with the GIL released, so threads use every core without a process start-up, a
    pickled configuration or an import per worker (the cold start is about 0.1 s instead of
    the seconds of a process cluster, and each task costs milliseconds less)."""
    n = workers or os.cpu_count() or 1
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError:
        pool = ProcessPoolExecutor(max_workers=n)
        return pool, [pool]
    warm = _CLUSTERS.get(n)
    if warm is None or warm[0].status != "running":
        with warnings.catch_warnings(), dask.config.set(_CLUSTER_CONFIG):
            # with the dashboard off, the scheduler's health endpoint still prefers port 8787
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=False,
                                   dashboard_address=None, silence_logs=logging.ERROR)
        if not _CLUSTERS:
            atexit.register(_close_clusters)
        warm = _CLUSTERS[n] = (Client(cluster, set_as_default=False), cluster)
    return warm[0].get_executor(), []


def _close(resources: list[Any], cancel: bool) -> None:
    for r in resources:
        if isinstance(r, Executor):
            r.shutdown(wait=True, cancel_futures=cancel)
        else:
            r.close()


def sweep(base_config: ExperimentConfig, grid: Mapping[str, Sequence[Any]] | None = None, *,
          trials: int = 150, samples: int = 0, seed: int = 0,
          distributions: Mapping[str, tuple[str, float, float]] | None = None,
          executor: Executor | Any | None = None, out: str | os.PathLike[str] | None = None,
          workers: int | None = None, progress: bool = False,
          points: Sequence[Mapping[str, Any]] | None = None,
          curves: bool = False, checkpoint_every: int | None = None,
          known: Mapping[tuple[Any, ...], Result | Future[Any]] | None = None) -> SweepTable:
    """Runs `base_config.replace(**point)` for every combination of `grid` ({field: values}),
    `trials` trials each, and returns the `SweepTable` (one row per run, grid order).

    `points=[{field: value, ...}, ...]` runs those points instead of a product grid (a field
    a point leaves out takes the base value; the swept columns are every field any point
    names). `curves=True` adds each run's per-trial RMS and max |w| (`CURVE_COLUMNS`).

    `samples=N` (> 0) runs every point N times with the `distributions` ({field: (kind, a, b)},
    see `DISTRIBUTION_KINDS`; default `UNCERTAIN` without the swept fields) drawn by `draw` from
    `seed`. `executor`: any `concurrent.futures.Executor` (or a `distributed.Client`); None
    uses the process-wide local Dask cluster of `workers` threads (default: one per core;
    started by the first sweep, reused, closed at exit), or a process pool without Dask.
    `out`: stream rows to a CSV and resume from it (module docstring); with
    `checkpoint_every=K` too, every row also checkpoints every K trials into a `checkpoints/`
    folder beside the CSV, so a long row resumes inside the row.

    `known={point: result}` takes the results of some points instead of running them: a point
    is the tuple of its values of the swept fields, in the grid's order (`grid_configs` gives
    every point's key and configuration), and its result a `Result` of that configuration (the
    name aside) asked for `trials` trials or more (a longer run gives its first `trials`,
    `Result.head`), or a `concurrent.futures.Future` of one, e.g. of a run still going in the
    same executor. The row is formed from it as `run_config` forms its own (`result_metrics`;
    `wall_s` None), is streamed to `out` like any other, and counts in the progress; the other
    points are submitted at once, and the sweep waits for a known Future that is not done. A
    Future that raised gives a row with that `error`, as a failed run does. Only without
    Monte Carlo (`samples=0`); a result of another configuration or fewer trials, or a point
    not in the sweep, is a ValueError.

    An unknown field or bad sweep argument raises ValueError at once; a value that makes the
    configuration (or its run) fail gives a row with that `error`.
    """
    if not isinstance(base_config, ExperimentConfig):
        raise ValueError(f"base_config: must be an ExperimentConfig, got {type(base_config)}")
    grid = _grid(grid, points)
    if not isinstance(trials, int) or isinstance(trials, bool) or trials < 1:
        raise ValueError(f"trials: must be an int >= 1, got {trials!r}")
    if not isinstance(samples, int) or isinstance(samples, bool) or samples < 0:
        raise ValueError(f"samples: must be an int >= 0, got {samples!r}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed: must be an int >= 0, got {seed!r}")
    if checkpoint_every is not None and (not isinstance(checkpoint_every, int)
                                         or isinstance(checkpoint_every, bool)
                                         or checkpoint_every < 1):
        raise ValueError(f"checkpoint_every: must be an int >= 1, got {checkpoint_every!r}")
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers: must be an int >= 1, got {workers!r}")
    if executor is not None and not isinstance(executor, Executor):
        if not hasattr(executor, "get_executor"):
            raise ValueError(f"executor: must be a concurrent.futures.Executor or a "
                             f"distributed.Client, got {type(executor)}")
        executor = executor.get_executor()
    if samples:
        if distributions is None:
            dists = {k: v for k, v in UNCERTAIN.items() if k not in grid}
        else:
            dists = dict(distributions)
            both = sorted(set(dists) & set(grid))
            if both:
                raise ValueError(f"distributions: {', '.join(both)} also swept in the grid")
        base_values = base_config.to_dict(full=True)
        for name, spec in dists.items():
            _distribution(name, spec, base_values)
    else:
        dists = {}
    swept = list(grid)
    drawn = sorted(dists)
    mc_seed = seed if samples else None
    metric_columns = METRIC_COLUMNS + (CURVE_COLUMNS if curves else ())
    columns = (*swept, *_KEY_COLUMNS, *drawn, *metric_columns, _ID_COLUMN)
    sweep_id = _sweep_id(base_config, swept, trials, dists)
    jobs = _jobs(base_config, grid, samples, seed, dists, points)
    given = _known(known, jobs, swept, base_config, trials, samples)

    def key_row(job: _Job, metrics: dict[str, Any]) -> dict[str, Any]:
        return {**job.values, "sample": job.sample, "mc_seed": mc_seed, **job.drawn,
                **metrics, _ID_COLUMN: sweep_id}

    rows: dict[int, dict[str, Any]] = {}
    path = _csv_path(out) if out is not None else None
    if path is not None and path.exists():
        done = _read_existing(path, columns, sweep_id, swept, metric_columns)
        for job in jobs:
            prev = done.get(job.key(swept, mc_seed))
            if prev is not None:
                metrics = {m: prev[m] for m in metric_columns}
                rows[job.order] = key_row(job, metrics)
    elif path is not None:
        path.write_text(_csv_text(columns, []), newline="")
    # Longest runs first (the network's share of a run grows with frequency x layers), so the
    # last runs to finish are short ones and no core idles through a long tail; the rows keep
    # the grid's order.
    todo = sorted((j for j in jobs if j.order not in rows and j.order not in given),
                  key=lambda j: -_work(j.config))

    resources: list[Any] = []
    if todo and executor is None:
        executor, resources = _default_executor(workers)
    bar = Progress(len(jobs), "sweep", progress, unit="run")
    fh = open(path, "a", newline="") if path is not None else None  # noqa: SIM115
    finished = False
    futures: dict[Future[dict[str, Any]], _Job] = {}
    waiting: dict[Future[Any], list[_Job]] = {}  # the known Futures (the caller's, not ours)

    def finish(job: _Job, metrics: dict[str, Any]) -> None:
        row = key_row(job, {m: metrics.get(m) for m in metric_columns})
        rows[job.order] = row
        if fh is not None:
            fh.write(_csv_text(columns, [row], header=False))
            fh.flush()
        bar.set(len(rows), rms=row["final_rms_deg"])

    try:
        for job in todo:
            assert executor is not None
            if checkpoint_every is not None and path is not None:
                futures[executor.submit(run_config, job.config, trials, curves,
                                        str(path.parent / "checkpoints"),
                                        checkpoint_every)] = job
            else:
                futures[executor.submit(run_config, job.config, trials, curves)] = job
        bar.set(len(rows))
        for order, res in given.items():
            if order in rows:
                continue  # resumed from out
            if isinstance(res, Future):
                waiting.setdefault(res, []).append(jobs[order])
            else:
                finish(jobs[order], result_metrics(_stand_in(res, jobs[order], trials), curves))
        for fut in as_completed([*futures, *waiting]):
            if fut in waiting:
                for job in waiting[fut]:
                    finish(job, _known_metrics(fut, job, trials, curves))
                continue
            try:
                metrics = fut.result()
            except Exception as e:  # the executor failed (a worker died): not the run
                metrics = dict.fromkeys(metric_columns)
                metrics["error"] = f"executor: {type(e).__name__}: {e}".replace("\n", " ")
            finish(futures[fut], metrics)
        finished = True
    finally:
        if not finished:
            for f in futures:
                f.cancel()
        bar.close()
        if fh is not None:
            fh.close()
        _close(resources, cancel=not finished)
    return SweepTable([rows[j.order] for j in jobs], columns, swept, drawn)


def tradeoff_figure(table: SweepTable | str | os.PathLike[str], path: str | os.PathLike[str],
                    **kwargs: Any) -> dict[str, Any]:
    """The trade-off heat map of a sweep table (or of a sweep CSV): final RMS over frequency x
    layers, diverged cells hatched, the divergence boundary drawn; saved to `path`. Returns
    the drawn grid (see `neuroadaptive.sweep_plots.heatmap`, which takes the same keywords)."""
    from neuroadaptive import sweep_plots

    if not isinstance(table, SweepTable):
        table = SweepTable.from_csv(table)
    return sweep_plots.heatmap(table, path, **kwargs)
