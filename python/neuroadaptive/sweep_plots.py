"""Figures of a sweep table: the trade-off heat map and line plots (matplotlib, Agg, no display).

Where a cell holds several runs (Monte Carlo samples, or swept fields not on the axes) it shows
the median final RMS of the runs that neither failed nor diverged, and the fraction that
diverged. A cell counts as diverged when at least half its runs diverged; the divergence
boundary is drawn on the grid edges between diverged and stable cells.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from neuroadaptive.sweep import SweepTable

__all__ = ["axes_fields", "heatmap", "lines", "plots"]


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def axes_fields(table: SweepTable) -> tuple[str | None, str | None]:
    """(x, y) of the trade-off figures: layers over frequency when both are swept, otherwise the
    first two swept fields (None where there are fewer)."""
    swept = list(table.swept)
    if "layers" in swept and "frequency_hz" in swept:
        return "layers", "frequency_hz"
    x = swept[1] if len(swept) > 1 else (swept[0] if swept else None)
    y = swept[0] if len(swept) > 1 else None
    return x, y


def _order(values: Sequence[Any]) -> list[Any]:
    """Distinct values, numbers ascending, then everything else by its text."""
    seen: list[Any] = []
    for v in values:
        if v not in seen:
            seen.append(v)
    nums = [v for v in seen if isinstance(v, int | float) and not isinstance(v, bool)]
    rest = [v for v in seen if v not in nums]
    return sorted(nums) + sorted(rest, key=str)


def _label(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _cell_stats(rows: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in rows if not r.get("error")]
    stable = [r["final_rms_deg"] for r in ok
              if not r.get("diverged") and r.get("final_rms_deg") is not None]
    layers = [r["layers_used"] for r in ok if r.get("layers_used") is not None]
    return {
        "n": len(rows), "failed": len(rows) - len(ok),
        "diverged": sum(1 for r in ok if r.get("diverged")),
        "rms": float(np.median(stable)) if stable else math.nan,
        "rms_all": stable,
        "frac": (sum(1 for r in ok if r.get("diverged")) / len(ok)) if ok else math.nan,
        "layers_used": int(np.median(layers)) if layers else None,
    }


def _grid(table: SweepTable, x: str | None, y: str | None) -> tuple[list[Any], list[Any],
                                                                    list[list[dict[str, Any]]]]:
    recs = table.records()
    xs = _order([r[x] for r in recs]) if x else [None]
    ys = _order([r[y] for r in recs]) if y else [None]
    cells = [[_cell_stats([r for r in recs if (x is None or r[x] == xv)
                           and (y is None or r[y] == yv)]) for xv in xs] for yv in ys]
    return xs, ys, cells


def heatmap(table: SweepTable, path: str | os.PathLike[str], *, x: str | None = None,
            y: str | None = None, title: str | None = None) -> dict[str, Any]:
    """RMS over `y` (rows, default frequency_hz) x `x` (columns, default layers) as a heat map,
    saved to `path`. Diverged cells are hatched and the divergence boundary is a thick red line;
    failed cells are grey. Each cell is labelled with its RMS (deg), the layers used when they
    differ from the column (layers="fit"), and the diverged share when some runs diverged.

    Returns what it drew: {"x", "y": field names, "xs", "ys": axis values, "rms": median final
    RMS per cell (ys x xs, NaN where none), "diverged_fraction", "diverged": the cells marked}.
    """
    from matplotlib.colors import LogNorm, Normalize
    from matplotlib.patches import Rectangle

    plt = _pyplot()
    dx, dy = axes_fields(table)
    x = x or dx
    y = y or dy
    xs, ys, cells = _grid(table, x, y)
    rms = np.array([[c["rms"] for c in row] for row in cells], dtype=float)
    frac = np.array([[c["frac"] for c in row] for row in cells], dtype=float)
    finite = rms[np.isfinite(rms)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (1.0, 10.0)
    norm = (LogNorm(vmin=lo, vmax=hi) if lo > 0 and hi / lo > 10
            else Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0))
    # enough digits to tell the cells apart
    digits = 3 if not finite.size or hi - lo > 0.01 * max(abs(hi), 1e-12) else 5
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(xs), 1.4 + 0.9 * len(ys)))
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
    im = ax.imshow(np.ma.masked_invalid(rms), origin="lower", cmap=cmap, norm=norm,
                   aspect="auto", extent=(-0.5, len(xs) - 0.5, -0.5, len(ys) - 0.5))
    diverged = frac >= 0.5
    for i, _yv in enumerate(ys):
        for j, xv in enumerate(xs):
            c = cells[i][j]
            if c["n"] == 0:
                continue
            text = []
            if c["failed"] == c["n"]:
                text.append("error")
            else:
                text.append(f"{c['rms']:.{digits}g}\u00b0" if math.isfinite(c["rms"]) else "--")
                if c["layers_used"] is not None and x == "layers" and xv != c["layers_used"]:
                    text.append(f"m={c['layers_used']}")
                if c["diverged"]:
                    text.append(f"div {c['diverged']}/{c['n'] - c['failed']}")
            if diverged[i, j]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="xx",
                                       edgecolor="tab:red", linewidth=0))
            shade = im.cmap(im.norm(c["rms"])) if math.isfinite(c["rms"]) else (0.85,) * 3
            dark = 0.299 * shade[0] + 0.587 * shade[1] + 0.114 * shade[2] < 0.5
            ax.text(j, i, "\n".join(text), ha="center", va="center", fontsize=8,
                    color="white" if dark else "black")
    # the divergence boundary: grid edges between a diverged and a stable cell
    for i in range(len(ys)):
        for j in range(len(xs)):
            if j + 1 < len(xs) and _differs(frac[i, j], frac[i, j + 1]):
                ax.plot([j + 0.5, j + 0.5], [i - 0.5, i + 0.5], color="tab:red", lw=3)
            if i + 1 < len(ys) and _differs(frac[i, j], frac[i + 1, j]):
                ax.plot([j - 0.5, j + 0.5], [i + 0.5, i + 0.5], color="tab:red", lw=3)
    ax.set_xticks(range(len(xs)), [_label(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_label(v) for v in ys])
    ax.set_xlabel(_axis_name(x))
    ax.set_ylabel(_axis_name(y))
    ax.set_xlim(-0.5, len(xs) - 0.5)
    ax.set_ylim(-0.5, len(ys) - 0.5)
    fig.colorbar(im, ax=ax, label="final RMS error (deg)")
    ax.set_title(title or "Final RMS error; hatched: diverged, red line: divergence boundary",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return {"x": x, "y": y, "xs": xs, "ys": ys, "rms": rms, "diverged_fraction": frac,
            "diverged": diverged}


def _differs(a: float, b: float) -> bool:
    if not (math.isfinite(a) and math.isfinite(b)):
        return False
    return (a >= 0.5) != (b >= 0.5)


def _axis_name(name: str | None) -> str:
    return {"layers": "CMAC layers m", "frequency_hz": "network rate (Hz)",
            None: ""}.get(name, name or "")


def lines(table: SweepTable, path: str | os.PathLike[str], *, x: str | None = None,
          by: str | None = None, title: str | None = None) -> None:
    """Final RMS over `x` (default layers, placed at the layers actually used, so a
    layers="fit" point sits at its size), one line per value of `by` (default frequency_hz),
    saved to `path`. Several runs per point: the median, with the 10-90 % band shaded. Diverged
    runs are crosses (in their line's colour) along the top edge."""
    plt = _pyplot()
    dx, dy = axes_fields(table)
    x = x or dx
    by = by or dy
    recs = [r for r in table.records() if not r.get("error")]
    groups = _order([r[by] for r in recs]) if by else [None]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    numeric_x = x is not None and all(
        isinstance(r.get("layers_used" if x == "layers" else x), int | float) for r in recs)
    xs_all = _order([r[x] for r in recs]) if x else [None]

    def position(r: dict[str, Any]) -> float:
        if x is None:
            return 0.0
        if numeric_x:
            return float(r["layers_used"] if x == "layers" else r[x])
        return float(xs_all.index(r[x]))

    any_div = False
    ticks: set[float] = set()
    for g in groups:
        div_x: list[float] = []
        rows = [r for r in recs if by is None or r[by] == g]
        pts: dict[Any, list[dict[str, Any]]] = {}
        for r in rows:
            pts.setdefault(r[x] if x else None, []).append(r)
        px, med, p10, p90, fit_x, fit_y = [], [], [], [], [], []
        for xv in _order(list(pts)):
            group = pts[xv]
            for r in group:
                if r.get("diverged"):
                    div_x.append(position(r))
            stable = [r for r in group if not r.get("diverged")
                      and r.get("final_rms_deg") is not None]
            if not stable:
                continue
            vals = np.array([r["final_rms_deg"] for r in stable], dtype=float)
            pos = float(np.median([position(r) for r in stable]))
            px.append(pos)
            ticks.add(pos)
            med.append(float(np.median(vals)))
            p10.append(float(np.percentile(vals, 10)))
            p90.append(float(np.percentile(vals, 90)))
            if isinstance(xv, str):
                fit_x.append(pos)
                fit_y.append(med[-1])
        label = f"{_label(g)} Hz" if by == "frequency_hz" else (
            f"{by} = {_label(g)}" if by else "final RMS")
        (line,) = ax.plot(px, med, marker="o", label=label)
        if any(hi > lo for lo, hi in zip(p10, p90, strict=True)):
            ax.fill_between(px, p10, p90, color=line.get_color(), alpha=0.2, linewidth=0)
        if fit_x:
            ax.plot(fit_x, fit_y, linestyle="none", marker="*", markersize=14,
                    color=line.get_color())
        if div_x:
            any_div = True
            ax.plot(div_x, [1.0] * len(div_x), linestyle="none", marker="x", markersize=9,
                    markeredgewidth=2, color=line.get_color(),
                    transform=ax.get_xaxis_transform(), clip_on=False)
    if any_div:
        ax.plot([], [], linestyle="none", marker="x", color="0.3", markeredgewidth=2,
                label="diverged (top edge)")
    if numeric_x and x == "layers":
        ax.set_xscale("log", base=2)
        ax.set_xticks(sorted(ticks), [f"{t:g}" for t in sorted(ticks)])
        ax.minorticks_off()
    if not numeric_x and x is not None:
        ax.set_xticks(range(len(xs_all)), [_label(v) for v in xs_all])
    ax.set_xlabel(_axis_name(x) + (" (used; star: fit)" if x == "layers" else ""))
    ax.set_ylabel("final RMS error (deg)")
    ax.grid(True, alpha=0.3)
    if groups != [None] or any_div:
        ax.legend(fontsize=8)
    ax.set_title(title or "Trade-off: final RMS error per network rate", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plots(table: SweepTable, out_dir: str | os.PathLike[str]) -> list[str]:
    """Writes `tradeoff_heatmap.png` and `tradeoff_lines.png` into `out_dir`; their paths."""
    paths = [os.path.join(out_dir, "tradeoff_heatmap.png"),
             os.path.join(out_dir, "tradeoff_lines.png")]
    heatmap(table, paths[0])
    lines(table, paths[1])
    return paths
