"""Soak: 10,000 trials of the recommended learning configuration
(`paper.variant(paper.experiment(4), "robust")`), checkpointed every 1,000 trials, recording per
1,000 trials the mean and last RMS error, max |w| and the process's resident memory.

Prints the trend: the least-squares slope of the block means (deg per 1,000 trials) over the
blocks after the first (the first holds the learning itself), with its 95 % confidence interval
(Student's t on the slope's standard error). Passes (exit 0) when no metric is NaN, the run
never diverges, the resident memory after the first block grows by less than
`--rss-tolerance` MiB, and the slope's confidence interval does not lie wholly above zero (no
upward trend shown). Run it with

    python benches/soak.py --out soak.json
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import neuroadaptive as na
import numpy as np
from neuroadaptive import _core


def rss_mib() -> float:
    """This process's resident set size (MiB), from /proc/self/status."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def block_slope(trials: list[float], means: list[float]) -> dict[str, float]:
    """The least-squares slope of `means` against `trials` (per 1,000 trials) with its 95 %
    confidence interval (Student's t, n - 2 degrees of freedom); NaN with fewer than 3 blocks."""
    x = np.asarray(trials, float) / 1000.0
    y = np.asarray(means, float)
    n = x.size
    if n < 3:
        return {"slope": math.nan, "low": math.nan, "high": math.nan, "blocks": n}
    xc = x - x.mean()
    slope = float(xc @ (y - y.mean()) / (xc @ xc))
    resid = y - y.mean() - slope * xc
    se = math.sqrt(float(resid @ resid) / (n - 2) / float(xc @ xc))
    from scipy import stats

    t = float(stats.t.ppf(0.975, n - 2))
    return {"slope": slope, "low": slope - t * se, "high": slope + t * se, "blocks": n}


def soak(trials: int, every: int, checkpoint: Path) -> dict[str, object]:
    cfg = na.paper.variant(na.paper.experiment(4), "robust")
    sim = _core.Simulation(cfg.build_arm(), cfg.core_config())
    blocks: list[dict[str, float]] = []
    rms: list[float] = []
    nan = 0
    t0 = time.perf_counter()
    for k in range(trials):
        out = sim.run_trial()
        if out is None or out[0] is None:
            return {"diverged": sim.diverged(), "trials": k, "blocks": blocks}
        m = out[0]
        r = math.degrees(float(m["rms"]))  # type: ignore[arg-type]
        w = float(m["max_weight"])  # type: ignore[arg-type]
        nan += int(not (math.isfinite(r) and math.isfinite(w)))
        rms.append(r)
        if (k + 1) % every == 0:
            sim.save(checkpoint)
            weights = sim.weights
            block = {"trial": k + 1, "rms_mean_deg": float(np.mean(rms[-every:])),
                     "rms_last_deg": r, "max_abs_weight": w,
                     "weights_finite": bool(weights is None or np.isfinite(weights).all()),
                     "rss_mib": rss_mib(), "wall_s": time.perf_counter() - t0}
            blocks.append(block)
            print(f"{block['trial']:6d} trials  rms {block['rms_mean_deg']:.4f} deg "
                  f"(last {r:.4f})  max|w| {w:.4f}  rss {block['rss_mib']:.1f} MiB  "
                  f"{block['wall_s']:.0f} s", flush=True)
    return {"config": cfg.to_dict(), "trials": trials, "nan_metrics": nan, "diverged": None,
            "checkpoint_bytes": checkpoint.stat().st_size, "blocks": blocks}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10_000)
    ap.add_argument("--every", type=int, default=1_000)
    ap.add_argument("--rss-tolerance", type=float, default=8.0, metavar="MIB")
    ap.add_argument("--out", default="", help="write the numbers here (JSON)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        res = soak(args.trials, args.every, Path(d) / "soak.ckpt")
    blocks = res["blocks"]
    assert isinstance(blocks, list)
    growth = blocks[-1]["rss_mib"] - blocks[0]["rss_mib"] if len(blocks) > 1 else 0.0
    res["rss_growth_mib"] = growth
    later = blocks[1:]
    trend = block_slope([b["trial"] for b in later], [b["rms_mean_deg"] for b in later])
    res["trend"] = trend
    print(f"trend of the block means after the first block: {trend['slope']:+.5f} deg per "
          f"1,000 trials, 95 % CI [{trend['low']:+.5f}, {trend['high']:+.5f}] "
          f"({trend['blocks']} blocks)")
    rising = math.isfinite(trend["low"]) and trend["low"] > 0
    ok = (res["diverged"] is None and res.get("nan_metrics") == 0
          and all(b["weights_finite"] for b in blocks) and growth < args.rss_tolerance
          and not rising)
    res["passed"] = ok
    if args.out:
        Path(args.out).write_text(json.dumps(res, indent=1))
    print(f"soak {'passed' if ok else 'FAILED'}: rss growth after the first block "
          f"{growth:.2f} MiB (tolerance {args.rss_tolerance}), diverged {res['diverged']}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
