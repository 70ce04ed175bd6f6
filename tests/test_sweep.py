"""Parameter sweeps: Dask execution, resuming, failed rows, Monte Carlo, CLI, plots.

Short trials (0.5 s periods, 2-3 trials, small networks) keep every run in milliseconds.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
import sys
import zlib
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path

import neuroadaptive as na
import numpy as np
import pytest
from neuroadaptive import ExperimentConfig, cli, sweep_plots
from neuroadaptive.sweep import (
    UNCERTAIN,
    SweepTable,
    _default_executor,
    draw,
    grid_configs,
    trials_to_converge,
)

distributed = pytest.importorskip("distributed")

GRID = {"frequency_hz": [50.0, 100.0], "layers": [20, 40]}
TRIALS = 3


@pytest.fixture(scope="module")
def base() -> na.ExperimentConfig:
    return na.paper.experiment(4).replace(layers=50, period_s=0.5)


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


class CountingExecutor(ThreadPoolExecutor):
    """A thread pool that counts submissions (the core releases the GIL)."""

    def __init__(self, workers: int = 2) -> None:
        super().__init__(max_workers=workers)
        self.submitted = 0
        self.configs: list[dict[str, object]] = []

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        self.submitted += 1
        self.configs.append(args[0])
        return super().submit(fn, *args, **kwargs)


def _direct(base: na.ExperimentConfig, trials: int = TRIALS, **point: object) -> na.Result:
    return na.run(base.replace(**point), trials)


# --- trials_to_converge ---------------------------------------------------------------------


def _brute_force(r: np.ndarray, tol: float, window: int) -> int | None:
    """Forward search straight from the definition."""
    n_trials = len(r)
    for n in range(1, n_trials + 1):
        if all(abs(r[k] - r[-1]) <= tol * r[-1] for k in range(n - 1, n_trials)):
            return n if n_trials - n + 1 >= window else None
    return None


def test_trials_to_converge_exponential_matches_closed_form() -> None:
    # r_k = 1 + 9 exp(-k / 10), k = 1..150: inside 5 % of r_150 once
    # 9 (exp(-k/10) - exp(-15)) <= 0.05 r_150, i.e. k >= -10 ln(0.05 r_150 / 9 + exp(-15)).
    k = np.arange(1, 151)
    r = 1 + 9 * np.exp(-k / 10)
    expected = math.ceil(-10 * math.log(0.05 * r[-1] / 9 + math.exp(-15)))
    assert trials_to_converge(r) == expected == 52
    assert trials_to_converge(r, tol=0.01) == _brute_force(r, 0.01, 10)


def test_trials_to_converge_counts_from_the_last_entry_into_the_band() -> None:
    r = np.full(60, 1.0)
    r[:5] = [5, 4, 3, 2, 1.5]
    r[30] = 1.2  # a burst after the curve had settled
    assert trials_to_converge(r) == 32 == _brute_force(r, 0.05, 10)
    rng = np.random.default_rng(3)
    for _ in range(50):
        curve = np.abs(rng.normal(1.0, 0.04, 40)) + np.exp(-np.arange(40) / rng.uniform(1, 8))
        assert trials_to_converge(curve, window=5) == _brute_force(curve, 0.05, 5)


def test_trials_to_converge_none_when_not_settled_or_diverged() -> None:
    assert trials_to_converge(np.linspace(10, 1, 150)) is None  # still falling at the end
    assert trials_to_converge(np.ones(9)) is None  # shorter than the window
    assert trials_to_converge(np.ones(9), window=9) == 1
    assert trials_to_converge(np.ones(20), diverged=True) is None
    assert trials_to_converge([1.0] * 19 + [math.nan]) is None
    # an absolute floor widens a band that 5 % of a tiny final RMS would make too narrow
    assert trials_to_converge([0.02] * 5 + [0.011] * 10) == 6
    assert trials_to_converge([0.02] * 5 + [0.011] * 10, atol=0.01) == 1
    with pytest.raises(ValueError, match="window"):
        trials_to_converge([1.0], window=0)


# --- the sweep on a real Dask LocalCluster ----------------------------------------------------


def test_sweep_on_local_cluster_equals_direct_runs(base, client) -> None:
    table = na.sweep(base, GRID, trials=TRIALS, executor=client.get_executor())
    rows = table.records()
    assert [(r["frequency_hz"], r["layers"]) for r in rows] == [
        (50.0, 20), (50.0, 40), (100.0, 20), (100.0, 40)]
    for r in rows:
        res = _direct(base, frequency_hz=r["frequency_hz"], layers=r["layers"])
        assert r["error"] is None
        assert r["final_rms_deg"] == res.final_rms_deg  # the same bits
        assert r["max_weight"] == float(np.max(res.max_weight))
        assert r["trials"] == res.trials == TRIALS
        assert r["layers_used"] == r["layers"]
        assert r["diverged"] is res.diverged
    assert len({r["final_rms_deg"] for r in rows}) == 4  # the points differ: not vacuous
    assert len(client.scheduler_info()["workers"]) == 2


def test_sweep_accepts_a_client_and_a_spawned_process_pool(base, client) -> None:
    ref = [r["final_rms_deg"] for r in na.sweep(base, GRID, trials=TRIALS, executor=client)]
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        got = [r["final_rms_deg"] for r in na.sweep(base, GRID, trials=TRIALS, executor=pool)]
    assert got == ref


def test_default_executor_falls_back_to_a_process_pool(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)  # "not installed"
    ex, resources = _default_executor(2)
    try:
        assert isinstance(ex, ProcessPoolExecutor)
        assert ex._max_workers == 2
    finally:
        ex.shutdown()


def test_default_cluster_runs_with_its_monitoring_slowed_and_leaves_the_config(base) -> None:
    import dask
    from neuroadaptive.sweep import _CLUSTER_CONFIG, _CLUSTERS

    before = {k: dask.config.get(k) for k in _CLUSTER_CONFIG}
    ex, resources = _default_executor(2)
    assert resources == []  # the shared cluster: kept warm, not closed by the caller
    client, cluster = _CLUSTERS[2]
    workers = list(cluster.workers.values())
    assert len(workers) == 2
    for w in workers:
        assert "profile" not in w.periodic_callbacks  # the 10 ms stack profiler is off
        assert w.periodic_callbacks["tick"].callback_time == 1000.0  # ms, not 20
    assert cluster.scheduler.WORKER_SATURATION == 1.0  # one task per worker thread at a time
    assert {k: dask.config.get(k) for k in _CLUSTER_CONFIG} == before  # the user's config
    cfg = base.replace(layers=20)
    ref = na.run(cfg, trials=2).final_rms_deg
    assert ex.submit(lambda: na.run(cfg, trials=2).final_rms_deg).result() == ref


def test_the_costliest_runs_are_submitted_first(base) -> None:
    # Same rate and size: the order follows the update's cost (smoothing, output smoothing,
    # projection, e-modification, the fused sigma rule); the table keeps the points' order.
    points = [{"robust": "sigma", "w_max": 0.0, "smoothing": 0.0},
              {"robust": "e_mod", "w_max": 0.0, "smoothing": 0.0},
              {"robust": "smoothing", "w_max": 0.0, "smoothing": 0.01},
              {"robust": "projection", "w_max": 0.15, "smoothing": 0.0},
              {"robust": "output_smoothing", "w_max": 0.0, "smoothing": 5.0}]
    with CountingExecutor(1) as ex:
        table = na.sweep(base, points=points, trials=1, executor=ex)
    assert [c["robust"] for c in ex.configs] == ["smoothing", "output_smoothing", "projection",
                                                  "e_mod", "sigma"]
    assert [r["robust"] for r in table] == [p["robust"] for p in points]
    assert all(r["error"] is None for r in table)


# --- resuming ----------------------------------------------------------------------------------


def _csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as fh:
        header, *rows = list(csv.reader(fh))
    return header, rows


def test_resume_runs_only_the_missing_rows(base, tmp_path) -> None:
    with CountingExecutor() as ex:
        first = na.sweep(base, GRID, trials=TRIALS, executor=ex, out=tmp_path)
        assert ex.submitted == 4
    path = tmp_path / "sweep.csv"
    header, rows = _csv_rows(path)
    assert len(rows) == 4
    removed = rows.pop(2)
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows([header, *rows])
    with CountingExecutor() as ex:
        again = na.sweep(base, GRID, trials=TRIALS, executor=ex, out=tmp_path)
        assert ex.submitted == 1
    assert [r["final_rms_deg"] for r in again] == [r["final_rms_deg"] for r in first]
    _, rows = _csv_rows(path)
    assert len(rows) == 4 and rows[-1][:2] == removed[:2]  # the rerun row appended last
    with CountingExecutor() as ex:
        na.sweep(base, GRID, trials=TRIALS, executor=ex, out=tmp_path)
        assert ex.submitted == 0


def test_resume_reruns_failed_and_truncated_rows_and_refuses_other_sweeps(base, tmp_path) -> None:
    out = tmp_path / "mine.csv"  # a .csv path is the file itself
    grid = {"frequency_hz": [300.0, 50.0], "layers": [20]}
    with CountingExecutor(1) as ex:  # one thread: rows finish in grid order
        na.sweep(base, grid, trials=TRIALS, executor=ex, out=out)
    text = out.read_text()
    assert text.splitlines()[-1].startswith("50.0,20,")
    out.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 12])  # a crash mid-row
    with CountingExecutor() as ex:
        table = na.sweep(base, grid, trials=TRIALS, executor=ex, out=out)
        assert ex.submitted == 2  # the failed 300 Hz row and the cut 50 Hz row run again
    assert table.records()[1]["final_rms_deg"] == _direct(base, frequency_hz=50.0,
                                                          layers=20).final_rms_deg
    with CountingExecutor() as ex:
        na.sweep(base, grid, trials=TRIALS, executor=ex, out=out)
        assert ex.submitted == 1  # only the failing configuration
    with pytest.raises(ValueError, match="another sweep"):
        na.sweep(base, grid, trials=TRIALS + 1, executor=ThreadPoolExecutor(1), out=out)
    with pytest.raises(ValueError, match="columns"):
        na.sweep(base, {"layers": [20]}, trials=TRIALS, executor=ThreadPoolExecutor(1), out=out)


def test_csv_round_trip_is_exact(base, tmp_path) -> None:
    grid = {"frequency_hz": [50.0], "learn": [(True,) * 6, (False,) * 4 + (True,) * 2]}
    table = na.sweep(base, grid, trials=TRIALS, samples=2, seed=4, executor=ThreadPoolExecutor(2))
    table.to_csv(tmp_path / "t.csv")
    back = SweepTable.from_csv(tmp_path / "t.csv")
    assert back.swept == ("frequency_hz", "learn")
    assert back.drawn == tuple(sorted(UNCERTAIN))
    for a, b in zip(table.records(), back.records(), strict=True):
        assert b["final_rms_deg"] == a["final_rms_deg"]
        assert b["stiffness"] == list(a["stiffness"])
        assert tuple(b["learn"]) == a["learn"] and b["sample"] == a["sample"]
    df = back.to_pandas()
    assert list(df.columns) == list(table.columns) and len(df) == 4


# --- failed rows -------------------------------------------------------------------------------


def test_failing_configurations_are_rows_not_crashes(base, client) -> None:
    grid = {"frequency_hz": [50.0, 300.0], "learn": [(True,) * 6, (True,) * 3]}
    rows = na.sweep(base, grid, trials=TRIALS, executor=client.get_executor()).records()
    assert len(rows) == 4
    ok, *bad = rows
    assert ok["error"] is None
    assert ok["final_rms_deg"] == _direct(base, frequency_hz=50.0).final_rms_deg
    assert "frequency_hz" in bad[1]["error"] and "whole multiple" in bad[1]["error"]
    assert "learn" in bad[0]["error"] and "6 entries" in bad[0]["error"]
    assert all(r["final_rms_deg"] is None and r["error"].startswith("ValueError") for r in bad)


def test_bad_sweep_arguments_raise_at_once(base) -> None:
    with pytest.raises(ValueError, match="unknown ExperimentConfig field"):
        na.sweep(base, {"frequncy_hz": [50]}, executor=ThreadPoolExecutor(1))
    with pytest.raises(ValueError, match="non-empty list"):
        na.sweep(base, {"layers": []}, executor=ThreadPoolExecutor(1))
    with pytest.raises(ValueError, match="trials"):
        na.sweep(base, GRID, trials=0, executor=ThreadPoolExecutor(1))
    with pytest.raises(ValueError, match="kind"):
        na.sweep(base, GRID, samples=2, distributions={"payload": ("beta", 0, 1)})
    with pytest.raises(ValueError, match="also swept"):
        na.sweep(base, {"payload": [0.1]}, samples=2, distributions={"payload": ("uniform", 0, 1)})
    with pytest.raises(ValueError, match="not a float"):
        na.sweep(base, {"nu": [0.1]}, samples=2, distributions={"layers": ("uniform", 1, 9)})


# --- known results -----------------------------------------------------------------------------


def _timeless(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_known_results_give_the_rows_of_running_them(base, tmp_path) -> None:
    grid = {"frequency_hz": [50.0, 100.0], "layers": [20]}
    with CountingExecutor() as ex:
        ref = na.sweep(base, grid, trials=2, executor=ex, curves=True).records()
    configs = grid_configs(base, grid)
    assert list(configs) == [(50.0, 20), (100.0, 20)]
    assert configs[(100.0, 20)] == base.replace(frequency_hz=100.0, layers=20)
    with ThreadPoolExecutor(1) as elsewhere, CountingExecutor() as ex:
        # a Result (its point's float given as an int), and a Future of a longer run under
        # another name, still going: its first 2 trials
        known = {(50, 20): na.run(configs[(50.0, 20)], 2),
                 (100.0, 20): elsewhere.submit(na.run, configs[(100.0, 20)].replace(
                     name="mine"), 6)}
        got = na.sweep(base, grid, trials=2, executor=ex, curves=True, out=tmp_path,
                       known=known).records()
        assert ex.submitted == 0
    assert _timeless(got) == _timeless(ref)  # value for value
    assert len({r["final_rms_deg"] for r in got}) == 2  # the points differ: not vacuous
    assert all(r["wall_s"] is None for r in got)
    with CountingExecutor() as ex:  # the known rows went to out like any other
        again = na.sweep(base, grid, trials=2, executor=ex, curves=True, out=tmp_path)
        assert ex.submitted == 0
    assert _timeless(again.records()) == _timeless(ref)
    with CountingExecutor() as ex:  # one known, one run
        part = na.sweep(base, grid, trials=2, executor=ex, known={(50.0, 20): known[(50, 20)]})
        assert [ExperimentConfig.from_dict(c) for c in ex.configs] == [configs[(100.0, 20)]]
    assert _timeless(part.records()) == _timeless([{k: r[k] for k in part.columns}
                                                   for r in ref])


def test_known_results_fail_as_runs_do_and_must_be_the_points(base) -> None:
    grid = {"frequency_hz": [50.0, 100.0], "layers": [20]}
    configs = grid_configs(base, grid)
    broke: Future[na.Result] = Future()
    broke.set_exception(RuntimeError("the run\nbroke"))
    with CountingExecutor() as ex:
        rows = na.sweep(base, grid, trials=2, executor=ex, known={(50.0, 20): broke}).records()
        assert ex.submitted == 1
    assert rows[0]["error"] == "RuntimeError: the run broke"
    assert rows[0]["final_rms_deg"] is None and rows[1]["error"] is None
    good = na.run(configs[(50.0, 20)], 2)
    done: Future[na.Result] = Future()
    done.set_result(good)
    for known, kwargs, message in (
            ({(50.0, 20): good}, {"samples": 2}, "Monte Carlo"),
            ({(75.0, 20): good}, {}, "not a point"),
            ({50.0: good}, {}, "tuple"),
            ({(100.0, 20): good}, {}, "another configuration .frequency_hz differ"),
            ({(50.0, 20): good}, {"trials": 3}, "asked for 2 trials"),
            ({(50.0, 20): good.summary()}, {}, "Result"),
            ({(100.0, 20): done}, {}, "another configuration"),  # found once it is done
    ):
        with CountingExecutor(1) as ex, pytest.raises(ValueError, match=message):
            na.sweep(base, grid, **{"trials": 2, **kwargs}, executor=ex, known=known)


# --- Monte Carlo -------------------------------------------------------------------------------


def test_monte_carlo_is_reproducible_and_seeded(base, client) -> None:
    grid = {"frequency_hz": [50.0, 100.0]}

    def mc(seed: int, executor) -> list[dict]:
        rows = na.sweep(base, grid, trials=2, samples=3, seed=seed, executor=executor).records()
        for r in rows:
            r.pop("wall_s")
        return rows

    a = mc(7, client.get_executor())
    assert mc(7, ThreadPoolExecutor(1)) == a  # same seed, other executor and order: same rows
    b = mc(8, ThreadPoolExecutor(2))
    assert [r["payload"] for r in b] != [r["payload"] for r in a]
    assert [r["final_rms_deg"] for r in b] != [r["final_rms_deg"] for r in a]
    assert [r["sample"] for r in a] == [0, 1, 2, 0, 1, 2] and {r["mc_seed"] for r in a} == {7}
    # common random numbers: sample s is the same plant at both grid points
    assert [r["stiffness"] for r in a[:3]] == [r["stiffness"] for r in a[3:]]
    assert len({tuple(r["stiffness"]) for r in a[:3]}) == 3
    # the drawn values are what ran: a direct run with them gives the same bits
    r = a[4]
    cfg = base.replace(frequency_hz=100.0, **{k: r[k] for k in UNCERTAIN})
    assert na.run(cfg, 2).final_rms_deg == r["final_rms_deg"]


def test_draws_follow_the_stated_distributions(base) -> None:
    n = 400
    d = [draw(UNCERTAIN, base, 11, s) for s in range(n)]
    k = np.array([x["stiffness"] for x in d])
    assert np.all((k >= 3.6) & (k <= 4.4)) and abs(k.mean() - 4.0) < 0.03
    assert abs(np.corrcoef(k.T)[0, 1]) < 0.15  # the joints draw independently
    p = np.array([x["payload"] for x in d])
    assert p.min() >= 0 and p.max() <= 1 and abs(p.mean() - 0.5) < 0.05
    w = np.array([x["filter_omega_f"] for x in d])
    assert w.min() >= 25 * math.pi and w.max() <= 50 * math.pi
    # each field has its own stream: SeedSequence([seed, sample, crc32(field)])
    rng = np.random.default_rng(np.random.SeedSequence([11, 5, zlib.crc32(b"payload")]))
    assert d[5]["payload"] == rng.uniform(0.0, 1.0, 1)[0]
    only = draw({"payload": UNCERTAIN["payload"]}, base, 11, 5)
    assert only == {"payload": d[5]["payload"]}  # independent of the other drawn fields
    rel = draw({"stiffness": ("relative", 0.5, 0.5)}, base.replace(stiffness=(2.0, 6.0)), 0, 0)
    assert rel == {"stiffness": [3.0, 9.0]}


# --- plots and CLI -----------------------------------------------------------------------------


def _synthetic_table() -> SweepTable:
    rows = []
    for f in (25.0, 50.0, 100.0):
        for m in (100, 200):
            for s in range(2):
                div = f == 25.0 or (f == 50.0 and m == 200 and s == 0)
                rows.append({"frequency_hz": f, "layers": m, "sample": s, "layers_used": m,
                             "final_rms_deg": 1.0 + f / 100 + m / 1000 + s, "diverged": div,
                             "error": None})
    rows.append({"frequency_hz": 100.0, "layers": "fit", "sample": 0, "layers_used": 300,
                 "final_rms_deg": 0.5, "diverged": False, "error": None})
    cols = ["frequency_hz", "layers", "sample", "layers_used", "final_rms_deg", "diverged",
            "error"]
    return SweepTable(rows, cols, swept=("frequency_hz", "layers"))


def test_tradeoff_figure_marks_the_divergence(tmp_path) -> None:
    table = _synthetic_table()
    grid = na.tradeoff_figure(table, tmp_path / "h.png")
    assert grid["x"] == "layers" and grid["y"] == "frequency_hz"
    assert grid["xs"] == [100, 200, "fit"] and grid["ys"] == [25.0, 50.0, 100.0]
    np.testing.assert_array_equal(grid["diverged"], [[True, True, False], [False, True, False],
                                                     [False, False, False]])
    np.testing.assert_allclose(grid["diverged_fraction"][1], [0.0, 0.5, np.nan])
    # 50 Hz, 200 layers: the median over the stable runs only (sample 1: 1 + 0.5 + 0.2 + 1)
    assert grid["rms"][1, 1] == pytest.approx(2.7)
    assert grid["rms"][2, 0] == pytest.approx(np.median([1 + 1 + 0.1, 1 + 1 + 0.1 + 1]))
    assert np.isnan(grid["rms"][0, 0]) and grid["rms"][2, 2] == 0.5
    assert (tmp_path / "h.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    sweep_plots.lines(table, tmp_path / "l.png")
    assert (tmp_path / "l.png").stat().st_size > 5000


def test_cli_sweep_writes_csv_and_plots(base, tmp_path, capsys) -> None:
    out = tmp_path / "sw"
    code = cli.main(["sweep", "--param", "frequency_hz=50,100", "--param", "layers=20",
                     "--param", "layers=40", "--trials", "2", "--set", "period_s=0.5",
                     "--set", "layers=50", "--out", str(out), "--workers", "2", "--quiet"])
    assert code == 0
    assert "4 runs of 2 trials" in capsys.readouterr().out
    table = SweepTable.from_csv(out / "sweep.csv")
    assert len(table) == 4 and table.swept == ("frequency_hz", "layers")
    for r in table.records():
        assert r["final_rms_deg"] == _direct(base, 2, frequency_hz=r["frequency_hz"],
                                             layers=r["layers"]).final_rms_deg
    for name in ("tradeoff_heatmap.png", "tradeoff_lines.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_cli_sweep_on_a_scheduler_with_monte_carlo(client, tmp_path, capsys) -> None:
    out = tmp_path / "mc"
    code = cli.main(["sweep", "--param", "frequency_hz=50,100", "--param", "layers=20",
                     "--samples", "2", "--seed", "3", "--trials", "2", "--set", "period_s=0.5",
                     "--out", str(out), "--scheduler", client.scheduler.address, "--quiet"])
    assert code == 0, capsys.readouterr().err
    rows = SweepTable.from_csv(out / "sweep.csv").records()
    assert len(rows) == 4 and {r["mc_seed"] for r in rows} == {3}
    assert (out / "tradeoff_heatmap.png").exists() and (out / "tradeoff_lines.png").exists()


@pytest.mark.parametrize(("args", "message"), [
    (["--param", "frequncy_hz=50"], "unknown ExperimentConfig field"),
    (["--param", "frequency_hz=300"], "frequency_hz=300"),
    (["--param", "layers=abc"], "layers='abc'"),
    (["--param", "layers=10,"], "empty value"),
    (["--param", "layers"], "expected field=v1,v2"),
    (["--param", "layers=10", "--base", "experiment9"], "experiment"),
])
def test_cli_sweep_errors_are_one_line(args, message, tmp_path, capsys) -> None:
    assert cli.main(["sweep", *args, "--trials", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_cli_sweep_unwritable_out(tmp_path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert cli.main(["sweep", "--param", "layers=10", "--out", str(blocker / "dir")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("neuroadaptive: error:") and err.count("\n") == 1


def test_cli_parses_values() -> None:
    assert cli._parse_param("layers=10,20,fit") == ("layers", [10, 20, "fit"])
    assert cli._parse_param("nu=0.001,2") == ("nu", [0.001, 2])
    assert cli._parse_param("encoders=true,False") == ("encoders", [True, False])
    assert cli._parse_param("learn=[1,1,1,1,0,0],[0,0,0,0,1,1]") == (
        "learn", [(1, 1, 1, 1, 0, 0), (0, 0, 0, 0, 1, 1)])


def test_an_option_left_off_keeps_the_sweep_id_it_had_before_it_existed(base, monkeypatch) -> None:
    sweep_module = sys.modules["neuroadaptive.sweep"]
    now = sweep_module._sweep_id(base, ("frequency_hz",), TRIALS, {})
    on = [sweep_module._sweep_id(base.replace(**{k: True}), ("frequency_hz",), TRIALS, {})
          for k in sweep_module._OPTIONS_OFF]
    full = na.ExperimentConfig.to_dict
    # A configuration from before the option existed: its dict has no such key.
    monkeypatch.setattr(na.ExperimentConfig, "to_dict", lambda self: {
        k: v for k, v in full(self).items() if k not in sweep_module._OPTIONS_OFF})
    assert sweep_module._sweep_id(base, ("frequency_hz",), TRIALS, {}) == now
    assert now not in on and len(set(on)) == len(on)  # each option on is another sweep
