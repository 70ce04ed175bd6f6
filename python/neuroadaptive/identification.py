"""One identification of the plant against every measurement the paper reports of the real
robot without the network (docs/paper.md#d20-the-identification).

The measurements (`MEASUREMENTS`, 15 of them): the four locked-rotor natural frequencies of
section 4.1, Fig. 3's three linear baselines (backstepping 5.0 deg, PID tuned with the payload
8.2 deg, PID tuned without it unstable with it) and Table 2's ultimate gains and periods of both
joints without and with the payload. Never Table 5, the 25 Hz runs or anything with the network:
those are the predictions the identified plant is then used to judge.

`evaluate(plant)` runs every measurement on a plant (a dict of `ExperimentConfig` plant fields,
`PLANT_FIELDS`) and returns one row per measurement: `name`, `paper`, `model`, `residual`
(`model / paper - 1`, None for the qualitative one) and `within` (15 %, or holds / does not).
Table 2 is run as the paper describes it, through one `ZNReading` of the procedure
(`ziegler_nichols`). `identify(structure)` searches a structure's free parameters
(`STRUCTURES`) for the smallest `objective`: squared log residuals of the quantitative
measurements, a unit penalty for a qualitative one that does not hold, and the manufacturer's
friction figures for the sister robot as a log-normal prior.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from neuroadaptive import _tables
from neuroadaptive._progress import Progress
from neuroadaptive.calibration import _plain
from neuroadaptive.experiment import (
    BARE_PLANT,
    PLANT_FIELDS,
    ExperimentConfig,
    Result,
    run_many,
)
from neuroadaptive.sweep import consistent_friction

__all__ = ["DEFLECTION", "GROUPS", "MEASUREMENTS", "PLANT_FIELDS", "PRIOR", "READINGS",
           "STRUCTURES", "TOLERANCE", "WEIGHTS", "Identification", "Measurement", "Parameter",
           "ZNReading", "conflicts", "count_within", "evaluate", "identify", "objective",
           "readings", "table2_jobs", "ziegler_nichols"]

#: A measurement counts as matched when the model is within this relative distance of it.
TOLERANCE = 0.15


_PLATFORM = _tables.PLATFORM
_PAYLOAD = float(_PLATFORM["payload_kg"])
_T2 = _tables.TABLE2
#: Table 2's P_u,2 with the payload as printed (4.2 s) is inconsistent with the same row's
#: T_i,2 = 0.21 s and T_d,2 = 0.053 s, which Ziegler-Nichols (T_i = P_u / 2, T_d = P_u / 8)
#: gives for 0.42 s; the identification reads it as 0.42 s and says so.
PU2_PAYLOAD_READ = 0.42


@dataclass(frozen=True)
class Measurement:
    """One measurement of the real robot: `name`, the paper's `value` (a number, or the text
    of a qualitative observation), where it is printed, and, for Table 2, the joint and
    payload of the experiment."""

    name: str
    value: float | str
    source: str
    kind: str  # "frequency", "baseline", "ku", "pu"
    joint: int = 0
    payload: float = 0.0
    note: str = ""


def _measurements() -> tuple[Measurement, ...]:
    f0 = _PLATFORM["natural_frequencies_hz_no_payload"]
    f1 = _PLATFORM["natural_frequencies_hz_with_payload"]
    fig3 = _tables.FIG3
    out = [
        Measurement("f1 without payload (Hz)", f0[0], "section 4.1", "frequency", 0, 0.0),
        Measurement("f2 without payload (Hz)", f0[1], "section 4.1", "frequency", 1, 0.0),
        Measurement("f1 with payload (Hz)", f1[0], "section 4.1", "frequency", 0, _PAYLOAD),
        Measurement("f2 with payload (Hz)", f1[1], "section 4.1", "frequency", 1, _PAYLOAD,
                    "the payload inertia is solved from it"),
        Measurement("backstepping RMS (deg)", fig3["backstepping_rms_deg"], "Fig. 3",
                    "baseline"),
        Measurement("PID tuned with payload RMS (deg)", fig3["pid_tuned_rms_deg"], "Fig. 3",
                    "baseline"),
        Measurement("PID tuned without payload", "diverges", "Fig. 3", "baseline",
                    note="unstable with the payload"),
    ]
    for payload, row in ((0.0, _T2["pid_pretuned"]), (_PAYLOAD, _T2["pid_tuned"])):
        where = "with payload" if payload else "without payload"
        for j in (0, 1):
            out.append(Measurement(f"Ku{j + 1} {where} (N m/rad)", row["Ku"][j], "Table 2",
                                   "ku", j, payload))
            pu, note = row["Pu_s"][j], ""
            if payload and j == 1:
                pu, note = PU2_PAYLOAD_READ, (f"printed {row['Pu_s'][j]} s; read as 0.42 s, "
                                              "which the same row's Ti,2 and Td,2 imply")
            out.append(Measurement(f"Pu{j + 1} {where} (s)", pu, "Table 2", "pu", j, payload,
                                   note))
    return tuple(out)


#: The 15 measurements of the real robot without the network.
MEASUREMENTS: tuple[Measurement, ...] = _measurements()


# ====================================================================== Table 2's procedure


#: The initial spring deflection of Table 2's experiment (rad), which the paper does not give:
#: identified with the default plant (`identify(..., free_reading=("deflection",))`) within
#: the springs' range, 0.05-0.5 rad; 9.6 deg.
DEFLECTION = 0.167

#: The "growth" criterion's allowance for a steady oscillation: the amplitude at the end at
#: least this fraction of the amplitude half-way (a saturated limit cycle is not exactly steady).
GROWTH_STEADY = 0.97


@dataclass(frozen=True)
class ZNReading:
    """One reading of section 4.2's Ziegler-Nichols procedure, which leaves open what the
    other joint did, how large "a large initial spring deflection" was and when an oscillation
    counts as "sustained" (docs/paper.md#d6-table-2-ziegler-nichols-on-the-model).

    The loop `u_j = K_p (0 - theta_j)` runs at 2 kHz through the encoders (`encoders`), the
    +-1 N m truncation (`u_max`) and the plant's drive, released at rest from a spring
    deflection `deflection` (rad), the other joint `other` ("held": rotor held at zero;
    "free": unpowered; "pid": under Table 2's PID of the same row). `criterion`:

    - "decay" (default): sustained when the oscillation's amplitude (half its peak-to-peak
      over one period) after `periods` periods is at least `sustain` of the first period's:
      what an observer watching a few periods calls "not dying out";
    - "growth": sustained only when it does not decay between the middle and the end of
      `periods` periods (a steady limit cycle of the saturated loop counts: within
      `GROWTH_STEADY`): the linear stability limit, observed in time.

    `K_u` is the smallest sustained gain (geometric bisection to `rtol` over `kp_range`),
    `P_u` the oscillation's period there (zero crossings after the first period).
    """

    other: str = "held"
    deflection: float = DEFLECTION
    criterion: str = "decay"
    sustain: float = 0.8
    periods: int = 5
    encoders: bool = True
    u_max: float = 1.0
    kp_range: tuple[float, float] = (0.02, 12.0)
    rtol: float = 0.01

    def __post_init__(self) -> None:
        if self.other not in ("held", "free", "pid"):
            raise ValueError(f"other: must be 'held', 'free' or 'pid', got {self.other!r}")
        if self.criterion not in ("decay", "growth"):
            raise ValueError(f"criterion: must be 'decay' or 'growth', got {self.criterion!r}")
        if not 0 < self.sustain <= 1:
            raise ValueError(f"sustain: must be in (0, 1], got {self.sustain!r}")
        if not (isinstance(self.periods, int) and self.periods >= 2):
            raise ValueError(f"periods: must be an int >= 2, got {self.periods!r}")
        if not (math.isfinite(self.deflection) and self.deflection > 0):
            raise ValueError(f"deflection: must be > 0, got {self.deflection!r}")
        lo, hi = self.kp_range
        if not (math.isfinite(hi) and 0 < lo < hi):
            raise ValueError(f"kp_range: must be (lo, hi) with 0 < lo < hi, got {self.kp_range!r}")
        if not (math.isfinite(self.rtol) and self.rtol > 0):
            raise ValueError(f"rtol: must be > 0, got {self.rtol!r}")
        if not (math.isfinite(self.u_max) and self.u_max > 0):
            raise ValueError(f"u_max: must be > 0, got {self.u_max!r}")


def _config(plant: Mapping[str, Any], payload: float, **cfg: Any) -> ExperimentConfig:
    """The plant `plant` on `BARE_PLANT` (what it leaves out: no friction, an ideal drive)."""
    return ExperimentConfig(payload=payload, network=False, **{**BARE_PLANT, **plant}, **cfg)


def _envelope(theta: np.ndarray, n: int) -> np.ndarray:
    """Half the peak-to-peak of `theta` over consecutive windows of `n` samples."""
    m = theta.size // n
    w = theta[: m * n].reshape(m, n)
    return 0.5 * (w.max(axis=1) - w.min(axis=1))


def _period(theta: np.ndarray, dt: float) -> float:
    y = theta - theta.mean()
    idx = np.nonzero((y[:-1] < 0) & (y[1:] >= 0))[0]
    if idx.size < 2:
        return math.nan
    t = (idx + y[idx] / (y[idx] - y[idx + 1])) * dt
    return float(np.mean(np.diff(t)))


def ziegler_nichols(plant: Mapping[str, Any], joint: int, payload: float,
                    reading: ZNReading = ZNReading()) -> dict[str, Any]:
    """Table 2's experiment on joint `joint` (0 or 1) of the plant `plant` (PLANT_FIELDS) with
    `payload` kg, by `reading`: `{"ku", "pu", "bracket", "runs"}`. `ku` is `kp_range[0]` with
    `"bracket": "sustained at the lowest gain"` when even that gain sustains, NaN when none in
    range does."""
    cfg = _config(plant, payload)
    arm = cfg.build_arm()
    dt = 1.0 / cfg.fast_hz
    period = 1.0 / float(arm.natural_frequencies()[joint])
    window = max(2, round(period / dt))
    duration = (reading.periods + 0.5) * period
    loop = dict(deflection=reading.deflection, duration=duration, dt=dt, other=reading.other,
                pid="tuned" if payload else "pretuned", u_max=reading.u_max,
                encoders=reading.encoders, loop_delay=cfg.loop_delay,
                amplifier_hz=cfg.amplifier_hz, torque_gain=cfg.torque_gain,
                filter=(cfg.filter_omega_f, cfg.filter_zeta))
    traces: dict[float, np.ndarray] = {}

    def sustained(kp: float) -> bool:
        th = arm.p_loop(joint, kp, **loop)
        traces[kp] = th
        if th.size < window * reading.periods:  # non-finite: it grew without bound
            return True
        env = _envelope(th, window)[: reading.periods]
        if reading.criterion == "decay":
            return bool(env[-1] >= reading.sustain * env[0])
        half = reading.periods // 2
        return bool(env[-1] >= GROWTH_STEADY * env[half])

    lo, hi = reading.kp_range
    if sustained(lo):
        ku, note = lo, "sustained at the lowest gain"
    elif not sustained(hi):
        return {"ku": math.nan, "pu": math.nan, "bracket": "none sustained in range",
                "runs": len(traces)}
    else:
        while hi / lo > 1.0 + reading.rtol:
            mid = math.sqrt(lo * hi)
            if sustained(mid):
                hi = mid
            else:
                lo = mid
        ku, note = hi, "bisection"
    th = traces[ku]
    pu = _period(th[window: window * reading.periods], dt)
    return {"ku": ku, "pu": pu, "bracket": note, "runs": len(traces)}


# ====================================================================== the measurements


def _given(what: str, res: Result, cfg: ExperimentConfig, trials: int) -> Result:
    """`res` standing in for `run(cfg, trials)`: a run of that configuration (the name and
    traces aside) asked for `trials` trials or more (its first `trials`, `Result.head`: the
    same bits); anything else is a ValueError, so that a stand-in never changes a number."""
    if not isinstance(res, Result):
        raise ValueError(f"{what}: must be a Result, got {type(res).__name__}")
    if res.config.replace(name=cfg.name) != cfg:
        raise ValueError(f"{what}: a run of another configuration ({res.config.name!r})")
    if res.trials_requested < trials:
        raise ValueError(f"{what}: a run of {res.trials_requested} trials, not {trials}")
    return res if res.trials_requested == trials else res.head(trials)


def table2_jobs(plant: Mapping[str, Any], executor: Executor,
                reading: ZNReading = ZNReading()) -> dict[tuple[int, float], Future[Any]]:
    """Table 2's experiments on `plant` by `reading`, submitted to `executor`: one Future of
    `ziegler_nichols` per (joint, payload) of `MEASUREMENTS`. `evaluate(zn=...)` and
    `readings(known=...)` take them, so that one reading run for both runs once."""
    return {(m.joint, m.payload): executor.submit(ziegler_nichols, plant, m.joint, m.payload,
                                                  reading)
            for m in MEASUREMENTS if m.kind == "ku"}


def _zn_given(what: str, zn: Mapping[tuple[int, float], Any]) -> dict[tuple[int, float], Any]:
    cases = {(m.joint, m.payload) for m in MEASUREMENTS if m.kind == "ku"}
    if not isinstance(zn, Mapping) or set(zn) != cases:
        raise ValueError(f"{what}: must map every (joint, payload) of Table 2 "
                         f"({sorted(cases)}) to a result of ziegler_nichols or a Future of "
                         "one (table2_jobs)")
    return dict(zn)


def _baselines(plant: Mapping[str, Any], trials: int, executor: Executor | None,
               known: Mapping[str, Result] | None = None) -> dict[str, dict[str, Any]]:
    """Fig. 3's baselines on `plant`, `trials` trials each; `known` gives some of their runs
    (`_given`), the rest are run."""
    from neuroadaptive.paper import BASELINES, baseline

    cfgs = {n: baseline(n, **{**BARE_PLANT, **plant}) for n in BASELINES}
    other = sorted(set(known or {}) - set(cfgs))
    if other:
        raise ValueError(f"baselines: {other[0]!r} is none of Fig. 3's baselines "
                         f"({', '.join(BASELINES)})")
    given = {n: _given(f"baselines[{n!r}]", r, cfgs[n], trials)
             for n, r in (known or {}).items()}
    todo = [n for n in BASELINES if n not in given]
    ran = dict(zip(todo, run_many([cfgs[n] for n in todo], trials, executor=executor),
                   strict=True))
    out = {}
    for n in BASELINES:
        r = given[n] if n in given else ran[n]
        rms = float(np.sqrt(np.mean(r.rms_deg**2))) if r.trials else math.nan
        out[n] = {"rms_deg": rms, "diverged": bool(r.diverged), "trials": r.trials}
    return out


def evaluate(plant: Mapping[str, Any], reading: ZNReading = ZNReading(), *, trials: int = 3,
             executor: Executor | None = None, baselines: Mapping[str, Result] | None = None,
             zn: Mapping[tuple[int, float], Any] | None = None) -> list[dict[str, Any]]:
    """Every measurement of `MEASUREMENTS` on `plant` (a dict of PLANT_FIELDS; fields left
    out are those of `BARE_PLANT`: no friction, an ideal drive): one row each with `name`,
    `paper`, `model`,
    `residual` (`model / paper - 1`; None for the qualitative row), `within` (|residual| <=
    TOLERANCE, or the observation holds), `source` and `note`. Fig. 3's RMS values are over
    `trials` trials (the three Fig. 3 shows), Table 2 by `reading`.

    Runs made already stand in for their own (nothing runs twice): `baselines={name: Result}`
    for Fig. 3's baselines (a run of `paper.baseline(name)` on this plant of `trials` trials or
    more, the traces aside; another configuration is a ValueError), `zn` for Table 2 by
    `reading` (`table2_jobs(plant, executor, reading)`: every (joint, payload), results or
    Futures)."""
    unknown = set(plant) - set(PLANT_FIELDS)
    if unknown:
        raise ValueError(f"plant: not plant fields: {', '.join(sorted(unknown))}")
    own = executor is None
    pool = ThreadPoolExecutor(2) if own else executor
    try:
        zn_jobs = (_zn_given("zn", zn) if zn is not None
                   else table2_jobs(plant, pool, reading))
        base = _baselines(plant, trials, pool, baselines)
        zn = {k: f.result() if isinstance(f, Future) else f for k, f in zn_jobs.items()}
    finally:
        if own:
            pool.shutdown()
    freqs = {p: _config(plant, p).build_arm().natural_frequencies() for p in (0.0, _PAYLOAD)}
    names = {"backstepping RMS (deg)": "backstepping",
             "PID tuned with payload RMS (deg)": "pid_tuned",
             "PID tuned without payload": "pid_pretuned"}
    rows = []
    for m in MEASUREMENTS:
        if m.kind == "frequency":
            model: float | str = float(freqs[m.payload][m.joint])
        elif m.kind in ("ku", "pu"):
            model = float(zn[(m.joint, m.payload)][m.kind])
        elif isinstance(m.value, str):
            b = base[names[m.name]]
            model = "diverges" if b["diverged"] else f"stable ({b['rms_deg']:.2f} deg)"
        else:
            b = base[names[m.name]]
            model = math.nan if b["diverged"] else b["rms_deg"]
        if isinstance(m.value, str):
            residual, within = None, model == m.value
        else:
            residual = float(model) / float(m.value) - 1.0
            within = bool(math.isfinite(residual) and abs(residual) <= TOLERANCE)
        rows.append({"name": m.name, "paper": m.value, "model": model, "residual": residual,
                     "within": within, "source": m.source, "note": m.note})
    return rows


def count_within(rows: Sequence[dict[str, Any]]) -> int:
    """How many rows of `evaluate` match."""
    return sum(bool(r["within"]) for r in rows)


# ====================================================================== the objective

#: The manufacturer's viscous friction at the output for the sister robot's drives
#: (N m s/rad, identified there from open-loop step responses), the prior's centre, and the
#: prior's spread: a factor `PRIOR["factor"]` is one standard deviation in log space.
PRIOR: Mapping[str, Any] = MappingProxyType({"rotor_viscous": (4.0, 1.5), "factor": 10.0,
                                             "weight": 1.0})


#: The objective's weight per source of measurement: Fig. 3's baselines track the very
#: trajectory, payload and rates of the experiments the twin is built to judge, and were run
#: as the paper states; Table 2's tuning experiment left its conditions unstated (the other
#: joint, the deflection, the observer's criterion), so each of its entries weighs less.
WEIGHTS: dict[str, float] = {"section 4.1": 1.0, "Fig. 3": 4.0, "Table 2": 1.0}


def objective(rows: Sequence[dict[str, Any]], plant: Mapping[str, Any] | None = None, *,
              prior: Mapping[str, Any] | None = PRIOR,
              weights: dict[str, float] | None = None,
              exclude: Sequence[str] = ()) -> float:
    """The identification's objective. Each quantitative measurement is taken as known to
    within the report's tolerance (TOLERANCE, 15 %): inside that band it costs nothing,
    outside it the squared distance of `ln(model / paper)` to the band (a diverged or
    undefined value counts as a factor 10). The qualitative observation costs 1 when it does
    not hold (a factor e outside the band). Each term is weighted by its source (`weights`,
    default `WEIGHTS`). With `prior` and `plant`, the manufacturer's viscous friction figures
    add `weight x sum_i (ln(b_i / b_prior,i) / ln(factor))^2`. Measurements named in
    `exclude` are left out (a leave-out fit, to see what the others alone ask for)."""
    band = math.log1p(TOLERANCE)
    w = WEIGHTS if weights is None else weights
    s = 0.0
    for r in rows:
        if r["name"] in exclude:
            continue
        if r["residual"] is None:
            s += 0.0 if r["within"] else w[r["source"]]
            continue
        v = r["residual"]
        d = abs(math.log1p(v)) if math.isfinite(v) and v > -1 else math.log(10.0)
        s += w[r["source"]] * max(0.0, d - band) ** 2
    if prior and plant is not None:
        b = plant.get("rotor_viscous", ExperimentConfig.rotor_viscous)
        b = (b, b) if isinstance(b, int | float) else b
        for bi, pi in zip(b, prior["rotor_viscous"], strict=True):
            s += prior["weight"] * (math.log(max(bi, 1e-6) / pi) / math.log(prior["factor"])) ** 2
    return s


# ====================================================================== the search


@dataclass(frozen=True)
class Parameter:
    """One free parameter of a structure: the plant field (and joint, for a pair; None sets
    both joints), its search bounds, and whether it is searched in log space."""

    field: str
    joint: int | None
    low: float
    high: float
    log: bool = True


def _per_joint(name: str, low: float, high: float) -> tuple[Parameter, Parameter]:
    return Parameter(name, 0, low, high), Parameter(name, 1, low, high)


#: Bounds of the searched parameters: viscous friction up to 6 N m s/rad (beyond the sister
#: robot's 4.0), Coulomb and static levels up to 0.5 N m (half the torque limit; RK4 with the
#: 0.015 rad/s smoothing width stays stable to 0.69 N m on the lighter rotor), the torque gain
#: up to 1 / 0.75 (the software's lumped efficiency: a drive cannot deliver more than a
#: lossless one), spring damping up to 0.1 N m s/rad.
_VISCOUS = _per_joint("rotor_viscous", 0.01, 6.0)
_COULOMB = _per_joint("rotor_coulomb", 0.001, 0.5)
_STATIC = _per_joint("rotor_static", 0.001, 0.5)
_GAIN = _per_joint("torque_gain", 0.2, 1.0 / 0.75)
_SPRING = _per_joint("spring_damping", 1e-4, 0.1)

#: The model structures tried, from today's calibration's family upward: each a base plant
#: (fixed values) and the free parameters searched. Every structure keeps Table 1, K = 4 and
#: the payload inertia solved from 2.0 Hz.
STRUCTURES: dict[str, dict[str, Any]] = {
    "shared friction": {
        "base": {"coulomb_width": 0.05},
        "free": (Parameter("rotor_viscous", None, 0.01, 6.0),
                 Parameter("rotor_coulomb", None, 0.001, 0.5)),
    },
    "per-joint friction": {
        "base": {"coulomb_width": 0.015},
        "free": (*_VISCOUS, *_COULOMB),
    },
    "per-joint friction and stiction": {
        "base": {"coulomb_width": 0.015},
        "free": (*_VISCOUS, *_COULOMB, *_STATIC),
    },
    "friction, stiction and drive": {
        "base": {"coulomb_width": 0.015, "loop_delay": 1},
        "free": (*_VISCOUS, *_COULOMB, *_STATIC, *_GAIN),
    },
    "friction, stiction and spring damping": {
        "base": {"coulomb_width": 0.015},
        "free": (*_VISCOUS, *_COULOMB, *_STATIC, *_SPRING),
    },
    "friction, stiction, drive and spring damping": {
        "base": {"coulomb_width": 0.015, "loop_delay": 1},
        "free": (*_VISCOUS, *_COULOMB, *_STATIC, *_GAIN, *_SPRING),
    },
}


@dataclass
class Identification:
    """What `identify` found for one structure: the plant, its rows and objective, how many
    measurements it matches, the search's history and its settings."""

    structure: str
    plant: dict[str, Any]
    rows: list[dict[str, Any]]
    objective: float
    within: int
    reading: dict[str, Any]
    evaluations: int
    seconds: float
    history: list[dict[str, Any]] = field(default_factory=list)
    excluded: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able values."""
        return _plain(asdict(self))


def _apply(base: dict[str, Any], free: Sequence[Parameter], x: np.ndarray) -> dict[str, Any]:
    """The plant at the unit-cube point `x`: every field of `BARE_PLANT` (no friction, an
    ideal drive), then the structure's `base`, then the free parameters."""
    plant = {**BARE_PLANT, **base}
    for p, u in zip(free, x, strict=True):
        u = min(max(float(u), 0.0), 1.0)
        v = (math.exp(math.log(p.low) + u * (math.log(p.high) - math.log(p.low))) if p.log
             else p.low + u * (p.high - p.low))
        if p.joint is None:
            plant[p.field] = v
        else:
            cur = plant[p.field]
            pair = list(cur) if isinstance(cur, tuple | list) else [cur, cur]
            pair[p.joint] = v
            plant[p.field] = tuple(pair)
    # Shared values as pairs; a static level below the Coulomb level means none above it.
    for k in ("rotor_viscous", "rotor_coulomb"):
        if isinstance(plant[k], int | float):
            plant[k] = (plant[k], plant[k])
    return {**plant, "rotor_static": tuple(consistent_friction(plant)["rotor_static"])}


def _fig3_screen(plant: dict[str, Any], trials: int, executor: Executor,
                 weights: dict[str, float]) -> float:
    """Fig. 3's part of `objective` alone (the cheap part: three closed-loop runs)."""
    base = _baselines(plant, trials, executor)
    band, w = math.log1p(TOLERANCE), weights["Fig. 3"]
    s = 0.0 if base["pid_pretuned"]["diverged"] else w
    for n, target in (("backstepping", _tables.FIG3["backstepping_rms_deg"]),
                      ("pid_tuned", _tables.FIG3["pid_tuned_rms_deg"])):
        v = base[n]["rms_deg"]
        d = abs(math.log(v / target)) if math.isfinite(v) and v > 0 else math.log(10.0)
        s += w * max(0.0, d - band) ** 2
    return s


def identify(structure: str, *, reading: ZNReading = ZNReading(), samples: int = 48,
             screen: int = 0, starts: int = 2, evaluations: int = 60, trials: int = 3,
             seed: int = 0, prior: Mapping[str, Any] | None = PRIOR,
             weights: dict[str, float] | None = None, exclude: Sequence[str] = (),
             progress: bool = False, free_reading: Sequence[str] = ()) -> Identification:
    """Searches `STRUCTURES[structure]` for the plant of smallest `objective`. With `screen`
    > 0, `screen` points of a scrambled Sobol sequence over the free parameters' bounds
    (log-uniform where `log`) are run through Fig. 3 alone (three closed-loop runs; Table 2's
    experiments cost ten times more) and the `samples` best go on; otherwise `samples` Sobol
    points. Each is evaluated on every measurement, then Nelder-Mead runs from the `starts`
    best, `evaluations` evaluations each, in the unit cube of the bounds. `free_reading`
    names `ZNReading` fields identified with the plant (only "deflection", over 0.05-0.5 rad,
    the springs' range). `exclude` leaves measurements out of the objective (they are still
    evaluated). Every evaluation is kept in `history` with its residuals. Deterministic for a
    `seed`."""
    from scipy.optimize import minimize
    from scipy.stats import qmc

    if structure not in STRUCTURES:
        raise ValueError(f"structure: must be one of {', '.join(map(repr, STRUCTURES))}, "
                         f"got {structure!r}")
    spec = STRUCTURES[structure]
    free = tuple(spec["free"])
    if set(free_reading) - {"deflection"}:
        raise ValueError(f"free_reading: only 'deflection' can be identified, got "
                         f"{sorted(set(free_reading) - {'deflection'})}")
    extra = tuple(Parameter(f, None, 0.05, 0.5) for f in free_reading)
    dim = len(free) + len(extra)
    t0 = time.perf_counter()
    history: list[dict[str, Any]] = []
    cache: dict[tuple[float, ...], float] = {}

    def point(x: np.ndarray) -> tuple[dict[str, Any], ZNReading]:
        x = np.clip(x, 0.0, 1.0)
        plant = _apply(spec["base"], free, x[: len(free)])
        rd = reading
        for p, u in zip(extra, x[len(free):], strict=True):
            rd = replace(rd, **{p.field: math.exp(math.log(p.low) + u * math.log(p.high / p.low))})
        return plant, rd

    def f(x: np.ndarray) -> float:
        # Outside the bounds' unit cube: the objective at the clipped point plus a penalty
        # (so Nelder-Mead turns back); the cache and the history hold the clipped point's.
        penalty = 10.0 * float(np.sum(np.clip(-x, 0, None) + np.clip(x - 1, 0, None)))
        key = tuple(np.round(np.clip(x, 0.0, 1.0), 6))
        if key in cache:
            return cache[key] + penalty
        plant, rd = point(np.asarray(key))
        rows = evaluate(plant, rd, trials=trials, executor=pool)
        val = objective(rows, plant, prior=prior, weights=weights, exclude=exclude)
        cache[key] = val
        history.append({"plant": plant, "deflection": rd.deflection, "objective": val,
                        "within": count_within(rows),
                        "residuals": {r["name"]: r["residual"] if r["residual"] is not None
                                      else bool(r["within"]) for r in rows}})
        bar.advance(note=f"best {min(cache.values()):.3f}")
        return val + penalty

    total = screen + samples + starts * evaluations
    with ThreadPoolExecutor(2) as pool, Progress(total, f"identify {structure}", progress,
                                                  unit="eval") as bar:
        if screen > 0:
            pts = qmc.Sobol(dim, scramble=True, seed=seed).random(screen)
            cheap = []
            for x in pts:
                cheap.append(_fig3_screen(point(x)[0], trials, pool, WEIGHTS if weights is None
                                          else weights))
                bar.advance(note="screening by Fig. 3")
            sob = pts[np.argsort(cheap, kind="stable")[:samples]]
        else:
            sob = qmc.Sobol(dim, scramble=True, seed=seed).random(samples)
        vals = [f(x) for x in sob]
        order = np.argsort(vals)[:starts]
        for i in order:
            x0 = sob[i]
            step = 0.15
            simplex = np.vstack([x0] + [np.clip(x0 + step * np.eye(dim)[k], 0, 1) if
                                        x0[k] + step <= 1 else x0 - step * np.eye(dim)[k]
                                        for k in range(dim)])
            minimize(f, x0, method="Nelder-Mead",
                     options={"initial_simplex": simplex, "maxfev": evaluations,
                              "xatol": 1e-3, "fatol": 1e-3})
    best = min(history, key=lambda h: h["objective"])
    rd = replace(reading, deflection=best["deflection"])
    rows = evaluate(best["plant"], rd, trials=trials)
    return Identification(structure=structure, plant=best["plant"], rows=rows,
                          objective=objective(rows, best["plant"], prior=prior,
                                              weights=weights, exclude=exclude),
                          within=count_within(rows), reading=asdict(rd),
                          evaluations=len(history), seconds=time.perf_counter() - t0,
                          history=history, excluded=list(exclude))


# ====================================================================== Table 2, every reading

#: The readings of section 4.2 that `readings` runs beside the linearised loop: the default
#: reading, then one change at a time (the other joint free or under its PID, smaller and
#: larger deflections up to what the springs allow, exact angles, the stricter "growth"
#: criterion, a stricter and a looser observer).
READINGS: dict[str, ZNReading] = {
    "default (held, 0.167 rad, decay 0.8 over 5 periods)": ZNReading(),
    "other joint free": ZNReading(other="free"),
    "other joint under its PID (eq. 77)": ZNReading(other="pid"),
    "deflection 0.05 rad": ZNReading(deflection=0.05),
    "deflection 0.1 rad": ZNReading(deflection=0.1),
    "deflection 0.2 rad": ZNReading(deflection=0.2),
    "deflection 0.4 rad": ZNReading(deflection=0.4),
    "exact angles (no encoders)": ZNReading(encoders=False),
    "criterion: growth (no decay over 10 periods)": ZNReading(criterion="growth", periods=10),
    "observer: decay 0.9 over 5 periods": ZNReading(sustain=0.9),
    "observer: decay 0.5 over 10 periods": ZNReading(sustain=0.5, periods=10),
}


def _linear_ku(plant: Mapping[str, Any], joint: int, payload: float) -> tuple[float, float]:
    """K_u, P_u of the loop linearised at rest (eigenvalues; the drive's delay as a Pade
    approximant, its amplifier as a lag, its torque gain dividing K_u)."""
    from neuroadaptive import calibration

    cfg = _config(plant, payload)
    arm_kwargs = {k: getattr(cfg, k) for k in ("payload_inertia", "rotor_viscous",
                                                 "rotor_coulomb", "coulomb_width",
                                                 "rotor_static", "stribeck_velocity",
                                                 "link_viscous", "spring_damping")}
    delay = cfg.loop_delay / cfg.fast_hz
    lag = 1.0 / (2 * math.pi * cfg.amplifier_hz) if cfg.amplifier_hz > 0 else 0.0
    r = calibration.ziegler_nichols(arm_kwargs, joint, "linear", payload=payload, delay=delay,
                                    lag=lag, kp_range=(0.02, 20.0))
    return r.ku / cfg.torque_gain[joint], r.pu


def readings(plant: Mapping[str, Any], *, executor: Executor | None = None,
             known: Mapping[ZNReading, Mapping[tuple[int, float], Any]] | None = None
             ) -> list[dict[str, Any]]:
    """Table 2's K_u and P_u on `plant` in every reading of `READINGS`, and linearised: one
    row per reading, joint and payload, with the paper's values beside. `known={reading:
    table2_jobs(plant, executor, reading)}` gives the experiments of some readings already
    run or running (e.g. the default reading's, run by `evaluate` too)."""
    own = executor is None
    pool = ThreadPoolExecutor(2) if own else executor
    cases = [(m.joint, m.payload) for m in MEASUREMENTS if m.kind == "ku"]
    paper = {(m.joint, m.payload, m.kind): m.value for m in MEASUREMENTS
             if m.kind in ("ku", "pu")}
    try:
        given = {rd: _zn_given(f"known[{rd!r}]", zn) for rd, zn in (known or {}).items()}
        jobs = {(name, j, p): given[rd][(j, p)] if rd in given
                else pool.submit(ziegler_nichols, plant, j, p, rd)
                for name, rd in READINGS.items() for j, p in cases}
        rows = []
        for j, p in cases:
            ku, pu = _linear_ku(plant, j, p)
            rows.append({"reading": "linearised at rest (eigenvalues)", "joint": j + 1,
                         "payload_kg": p, "Ku": ku, "Pu_s": pu})
        for (name, j, p), f in jobs.items():
            z = f.result() if isinstance(f, Future) else f
            rows.append({"reading": name, "joint": j + 1, "payload_kg": p, "Ku": z["ku"],
                         "Pu_s": z["pu"], "bracket": z["bracket"]})
    finally:
        if own:
            pool.shutdown()
    for r in rows:
        r["paper_Ku"] = paper[(r["joint"] - 1, r["payload_kg"], "ku")]
        r["paper_Pu_s"] = paper[(r["joint"] - 1, r["payload_kg"], "pu")]
    return rows


# ====================================================================== what conflicts

#: Groups of measurements whose joint consistency `conflicts` tests.
GROUPS: dict[str, tuple[str, ...]] = {
    "Fig. 3": tuple(m.name for m in MEASUREMENTS if m.source == "Fig. 3"),
    "Table 2 Ku1": tuple(m.name for m in MEASUREMENTS if m.kind == "ku" and m.joint == 0),
    "Table 2 Ku2": tuple(m.name for m in MEASUREMENTS if m.kind == "ku" and m.joint == 1),
}


def _within(value: float | bool | None) -> bool:
    if isinstance(value, bool):
        return value
    return value is not None and math.isfinite(value) and abs(value) <= TOLERANCE


def conflicts(history: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Which measurements a structure cannot match together, from every plant its search
    evaluated (`Identification.history`): the most measurements any plant matched and which it
    missed, and, for each group of `GROUPS`, the most matched by a plant that matches the
    whole group, with what that plant missed (None when no plant matched the group)."""
    def best(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
        if not rows:
            return None
        h = max(rows, key=lambda h: (h["within"], -h["objective"]))
        return {"within": h["within"], "objective": h["objective"], "plant": h["plant"],
                "deflection": h["deflection"],
                "missed": [n for n, v in h["residuals"].items() if not _within(v)]}

    out: dict[str, Any] = {"evaluations": len(history), "best": best(history)}
    for g, names in GROUPS.items():
        ok = [h for h in history if all(_within(h["residuals"][n]) for n in names)]
        out[f"with all of {g}"] = best(ok)
    return out
