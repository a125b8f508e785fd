"""Figures from result tables only (never runs a planner); headless (Agg) PNGs.

- :func:`plot_planning_times`: median planning time per scenario (one marker per run, median
  bar) from a batch run table, next to the paper's Table I times where the row has one.
- :func:`plot_robustness`: one panel per (domain, group) of a robustness sweep table: cost
  ``-log Pr`` of each series vs its x. Infinite costs (Pr = 0) are drawn on the panel's top
  edge with open triangles, above a dotted line labelled "inf".

Example
-------
>>> plot_planning_times("results/table1_runs.csv", "results/figures/table1_times.png")  # doctest: +SKIP
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lgp.batch_table import read_table  # noqa: E402
from lgp.errors import ConfigError  # noqa: E402

PAPER_TABLE1_TIMES_S = {
    ("A1", "GT+SF(T)"): 177.0, ("A1", "GT+RF"): 60.0, ("A1", "GT+SF(M)"): 142.0, ("A1", "GT+VF"): 95.0,
    ("A2", "GT+SF(M)"): 37.0, ("A2", "PT+SF(M)"): 25.0, ("A2", "FT+SF(M)"): 63.0, ("A2", "TT+SF(M)"): 40.0,
}
"""Planning times of the paper's Table I [s], keyed by (ablation, strategy)."""

RUN_KEY_COLUMNS = ("scenario", "config", "seed", "repeat")
"""Key columns of a batch run table (the last row of each key counts)."""


def _float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _require(rows: Sequence[Mapping], columns: Sequence[str], path) -> None:
    if rows:
        missing = [c for c in columns if c not in rows[0]]
        if missing:
            raise ConfigError(f"{path}: missing column(s) {missing}")


def paper_time_s(scenario: str, expected_strategy: str,
                 paper: Mapping[tuple[str, str], float] = PAPER_TABLE1_TIMES_S) -> float | None:
    """The paper's time for a run-table row: the ablation is the scenario name's prefix before
    the first underscore ("A1_table_high_mu" -> "A1"); None if the paper has no such row."""
    return paper.get((scenario.split("_", 1)[0], expected_strategy))


def plot_planning_times(runs_csv: str | Path, out_png: str | Path,
                        paper: Mapping[tuple[str, str], float] = PAPER_TABLE1_TIMES_S) -> Path:
    """Planning time [s] (log scale) per scenario and config: each successful run as a dot, the
    median as a bar tick; the paper's Table I time as a red star. Failed runs (error or no
    plan although one was expected) are counted in the tick label."""
    rows = read_table(runs_csv, RUN_KEY_COLUMNS)
    if not rows:
        raise ConfigError(f"{runs_csv}: no runs to plot")
    _require(rows, ("solve_s", "expected_strategy", "error", "matches"), runs_csv)
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    configs = list(dict.fromkeys(r["config"] for r in rows))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(scenarios) + 2.0), 4.8), constrained_layout=True)
    width = 0.7 / len(configs)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    labels, labelled = [], set()
    for i, scenario in enumerate(scenarios):
        group = [r for r in rows if r["scenario"] == scenario]
        expected = group[0]["expected_strategy"]
        bad = sum(1 for r in group if r["error"] or r["matches"] != "true")
        labels.append(f"{scenario}\n{expected or 'no plan'}" + (f"\n{bad} failed" if bad else ""))
        for j, config in enumerate(configs):
            times = [_float(r["solve_s"]) for r in group if r["config"] == config and not r["error"]]
            times = [t for t in times if math.isfinite(t) and t > 0]
            if not times:
                continue
            x = i + (j - (len(configs) - 1) / 2) * width
            label = f"{config} (runs)"
            ax.scatter([x] * len(times), times, s=12, color=colors[j % len(colors)], alpha=0.6,
                       label=None if label in labelled else label, zorder=3)
            labelled.add(label)
            ax.hlines(statistics.median(times), x - width / 2.5, x + width / 2.5, color=colors[j % len(colors)],
                      lw=2.5, zorder=4)
        t_paper = paper_time_s(scenario, expected, paper)
        if t_paper is not None:
            ax.scatter([i], [t_paper], marker="*", s=120, color="tab:red", zorder=5,
                       label=None if "paper" in labelled else "paper (Table I)")
            labelled.add("paper")
    ax.set_yscale("log")
    ax.set_xticks(range(len(scenarios)), labels, rotation=35, ha="right", rotation_mode="anchor", fontsize=7)
    ax.set_ylabel("planning time [s] (bar: median)")
    ax.set_title("Planning time per scenario vs the paper's Table I")
    ax.grid(True, which="both", axis="y", alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, out_png)


def plot_robustness(robustness_csv: str | Path, out_png: str | Path) -> Path:
    """One panel per (domain, group) of the sweep table: cost -log Pr[success] vs x per series.

    Infinite costs are plotted on the top edge (open triangles) above a dotted "inf" line.
    """
    rows = read_table(robustness_csv)
    if not rows:
        raise ConfigError(f"{robustness_csv}: no rows to plot")
    _require(rows, ("domain", "group", "series", "x", "x_unit", "cost"), robustness_csv)
    panels = list(dict.fromkeys((r["domain"], r["group"]) for r in rows))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 4.8), constrained_layout=True,
                             squeeze=False)
    for ax, (domain, group) in zip(axes[0], panels, strict=True):
        panel = [r for r in rows if (r["domain"], r["group"]) == (domain, group)]
        finite = [c for c in (_float(r["cost"]) for r in panel) if math.isfinite(c)]
        top = 1.15 * max(max(finite, default=1.0), 1.0)
        stagger = 0  # series with infinite points, each drawn a little higher so none hides another
        for k, series in enumerate(dict.fromkeys(r["series"] for r in panel)):
            pts = sorted((_float(r["x"]), _float(r["cost"])) for r in panel if r["series"] == series)
            xs = [x for x, _ in pts]
            ys = [c if math.isfinite(c) else math.nan for _, c in pts]
            style = "--" if k >= 4 else "-"
            (line,) = ax.plot(xs, ys, style, marker="o", ms=3, label=series)
            inf_x = [x for x, c in pts if math.isinf(c)]
            if inf_x:
                y = top * (1.0 + 0.035 * stagger)
                ax.plot(inf_x, [y] * len(inf_x), linestyle="none", marker="^", mfc="none", ms=6,
                        color=line.get_color(), clip_on=False)
                stagger += 1
        ax.axhline(top, color="0.5", lw=0.8, ls=":")
        ax.text(1.0, top * (1.0 + 0.035 * max(stagger - 1, 0)), "inf (Pr = 0) ", transform=ax.get_yaxis_transform(),
                ha="right", va="bottom", fontsize=7, color="0.3")
        ax.set_ylim(-0.02 * top, top * (1.06 + 0.035 * stagger))
        ax.set_xlabel(_x_label(panel))
        ax.set_ylabel("cost -log Pr[success]")
        ax.set_title(f"{domain}: {group}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2, frameon=False)
    return _save(fig, out_png)


def _x_label(panel: Sequence[Mapping]) -> str:
    unit = panel[0]["x_unit"]
    return {"N": "extra downward force [N]", "kg": "weight mass [kg]"}.get(unit, f"x [{unit}]")


def _save(fig, out_png: str | Path) -> Path:
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=130)
    plt.close(fig)
    return out
