"""`neuroadaptive reproduce`: a quick reproduction writes every section and figure."""

from __future__ import annotations

import json
import shutil
from concurrent.futures import ThreadPoolExecutor

import neuroadaptive as na
import numpy as np
import pytest
from doclinks import ROOT, markdown_links
from neuroadaptive import ExperimentConfig, cli, report
from neuroadaptive.sweep import METRIC_COLUMNS, grid_configs, result_metrics, run_config

SECTIONS = ("## Table 3", "## The plants against the robot's own measurements", "## Fig. 3",
            "## Table 5", "### 25 Hz", "### The network's readings", "## Configuration",
            "## The trade-off (sweep)", "## Claims", "## Figures")
FIGURES = ("fig3_linear_baselines.png", "fig4_deflection.png", "fig5_rms_per_trial.png",
           "fig6_max_weight.png", "fig7_summary.png", "fig8_tracking.png", "fig_25hz.png",
           "fig_tradeoff.png")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    # Laid out like the README's `reproduce --out results` in a checkout: docs/ beside results/
    # (a copy of the project's, when the tests run from the source tree).
    root = tmp_path_factory.mktemp("rep")
    if ROOT is not None:
        shutil.copytree(ROOT / "docs", root / "docs")
    out = root / "results"
    data = report.reproduce(out, trials=3, experiments=[2, 4], long_trials=12, progress=False)
    return out, data


@pytest.mark.skipif(ROOT is None, reason="needs the project's docs/")
def test_the_reports_links_resolve(quick) -> None:
    out, _ = quick
    md = out / "report.md"
    assert markdown_links(md) == []
    text = md.read_text()
    for target in ("../docs/paper.md#d3-weight-update-scaling",
                   "../docs/paper.md#d4-bursting-and-which-outputs-learn",
                   "../docs/paper.md#d1-natural-frequencies-and-the-payload-inertia",
                   "../docs/reproduction.md"):
        assert f"]({target})" in text, target


def test_a_report_outside_the_project_names_the_pages_as_text(tmp_path) -> None:
    assert report.docs_base(tmp_path) is None
    text = report.link_docs("see docs/paper.md#d3-weight-update-scaling.", None)
    assert text == "see `docs/paper.md#d3-weight-update-scaling`."
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "paper.md").write_text("# x\n")
    assert report.docs_base(tmp_path / "a" / "b") == "../../docs"
    ref = "docs/paper.md#d3-weight-update-scaling"
    assert report.link_docs(ref, "../docs") == f"[paper.md D3](../{ref})"


def test_quick_reproduction_writes_every_section_and_figure(quick) -> None:
    out, data = quick
    md = (out / "report.md").read_text()
    for s in SECTIONS:
        assert s in md, s
    for f in FIGURES:
        assert (out / f).stat().st_size > 5000, f
        assert f"]({f})" in md
    assert set(data["baselines"]) == {"backstepping", "pid_tuned", "pid_pretuned"}
    plants = report.REPORT_PLANTS
    assert plants[0] == na.paper.DEFAULT_PLANT_NAME and set(plants) == {"identified",
                                                                        "calibrated"}
    assert {(e["plant"], e["id"], e["variant"]) for e in data["experiments"]} == {
        (p, n, v) for p in plants for n in (2, 4) for v in na.paper.VARIANTS}
    assert len(data["hz25"]) == 2 * 3 * len(plants)
    # The identification table of every plant: one row per measurement, as the issue names it.
    for p in plants:
        rows = data["identification"][p]
        assert len(rows) == 15
        assert all({"name", "paper", "model", "residual", "within"} <= set(r) for r in rows)
    # The claims matrix: every claim on every plant and variant the run can compare.
    cells = {(c["claim"], c["plant"], c["variant"]) for c in data["claims"]}
    assert {("slower_and_larger_is_better", p, v) for p in plants
            for v in na.paper.VARIANTS} <= cells
    assert all(c["verdict"] in ("reproduced", "not reproduced", "cannot compare")
               for c in data["claims"])
    assert "| claim | identified / as_stated |" in md


def test_results_json_round_trips_through_the_loader(quick) -> None:
    out, _ = quick
    raw = json.loads((out / "results.json").read_text())
    for key in ("baselines", "experiments", "table3", "config", "identification", "claims",
                "table2_readings", "baselines_by_plant"):
        assert key in raw
    for e in raw["experiments"]:
        for key in ("id", "variant", "plant", "frequency_hz", "update", "layers", "rms_deg",
                    "final_rms_deg", "trials_to_converge", "diverged"):
            assert key in e
    loaded = report.load(out / "results.json")
    for e in loaded["experiments"]:
        res = e["loaded"]
        assert np.array_equal(res.rms_deg, np.asarray(e["rms_deg"], dtype=float))
        assert res.config.frequency_hz == e["frequency_hz"]
        assert res.layers == e["layers"]
        assert res.diverged == e["diverged"]
    t3 = raw["table3"]
    assert t3["frequencies_hz"] == [25, 50, 100, 200]
    assert len(t3["lambda_min"]) == len(t3["payloads_kg"]) == 3


class RecordingExecutor(ThreadPoolExecutor):
    """A thread pool that keeps the configuration of every run submitted to it (`run`'s
    ExperimentConfig or the sweep worker's config dict)."""

    def __init__(self) -> None:
        super().__init__(max_workers=2)
        self.configs: list[ExperimentConfig] = []

    def submit(self, fn, /, *args, **kwargs):  # type: ignore[no-untyped-def]
        cfg = args[0]
        self.configs.append(cfg if isinstance(cfg, ExperimentConfig)
                            else ExperimentConfig.from_dict(cfg))
        return super().submit(fn, *args, **kwargs)


def test_no_network_run_of_the_report_runs_twice() -> None:
    plant = na.paper.DEFAULT_PLANT_NAME
    runs = report.plan(1, experiments=[2, 4], plants=[plant])
    with RecordingExecutor() as pool:
        lasting, table, _ = report._network_runs(pool, runs, 1, 2, plant, progress=False)
    # Table 5's experiment 4 is the long runs' first trial, and the trade-off sweep's cells of
    # the report's own configurations take those runs' results: 3 of its 16 cells here.
    ran = [c.replace(name="") for c in pool.configs]
    assert len(ran) == len(runs) - 3 + len(lasting) + 16 - 3
    assert not any(a == b for i, a in enumerate(ran) for b in ran[i + 1:])
    rows = {(r["frequency_hz"], r["layers"]): r for r in table.records()}
    by_key = {r.key: r for r in runs}
    timed = [m for m in METRIC_COLUMNS if m != "wall_s"]
    cells = grid_configs(report.variant(na.paper.experiment(4), "learning")[0],
                         report.TRADEOFF_GRID)
    for point, key in (((50.0, 400), "exp4-learning"), ((100.0, 200), "exp2-learning"),
                       ((25.0, 800), "25hz-delta-learning")):
        res = by_key[key].result
        assert res is not None and res.trials == 1
        assert {m: rows[point][m] for m in timed} == {m: result_metrics(res)[m] for m in timed}
        ran_here = run_config(cells[point].to_dict(full=True), 1)  # what the sweep would say
        assert {m: rows[point][m] for m in timed} == {m: ran_here[m] for m in timed}
        assert rows[point]["wall_s"] is None
    assert sum(r["wall_s"] is not None and r["error"] is None for r in rows.values()) == 13


def test_the_learning_variant_names_and_justifies_every_change() -> None:
    runs = report.plan(3, experiments=[1])
    learning = [r for r in runs if r.variant == "learning" and r.experiment == 1
                and r.group == "table5"][0]
    fields = {c.field for c in learning.changes}
    assert fields == {"nu", "learn", "gamma"}
    assert all(len(c.reason) > 40 for c in learning.changes)
    assert learning.config.nu == pytest.approx(0.1 * learning.config.norm**2)
    as_stated = [r for r in runs if r.variant == "as_stated" and r.experiment == 1
                 and r.group == "table5"][0]
    assert (as_stated.config.gamma, as_stated.config.nu) == (0.2, 2.0)


def test_bad_input_is_one_line_and_nonzero(tmp_path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert cli.main(["reproduce", "--out", str(blocker / "sub"), "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("neuroadaptive: error:") and "\n" not in err
    assert cli.main(["reproduce", "--out", str(tmp_path / "r"), "--experiments", "9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "experiment" in err and "\n" not in err
    assert cli.main(["reproduce", "--out", str(tmp_path / "r"), "--plants", "nowhere"]) == 2
    err = capsys.readouterr().err.strip()
    assert "plant" in err and "\n" not in err
    assert not (tmp_path / "r").exists()
