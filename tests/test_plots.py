"""Plots read small synthetic tables (no planning) and write non-empty PNGs."""

from __future__ import annotations

import csv

import matplotlib.image as mpimg

from lgp.plots import paper_time_s, plot_planning_times, plot_robustness

RUN_HEADER = ["scenario", "config", "seed", "repeat", "found", "strategy", "steps", "solve_s",
              "expected_strategy", "expected_steps", "matches", "wall_s", "error"]


def _write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(header)
        writer.writerows(rows)
    return path


def _assert_png(path):
    image = mpimg.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100
    assert image.std() > 0.01  # something was drawn


def test_planning_times_plot(tmp_path):
    rows = [["A1_table_high_mu", "first", "0", str(k), "true", "GT+SF(T)", "4", f"{0.1 + 0.01 * k}",
             "GT+SF(T)", "4", "true", "1.0", ""] for k in range(3)]
    rows += [["A2_mat_PT", "first", "0", "0", "", "", "", "", "PT+SF(M)", "4", "", "0.5", "RuntimeError: x"],
             ["nut_one_arm", "first", "0", "0", "true", "FN+WF", "6", "1.4", "FN+WF", "6", "true", "2.0", ""]]
    runs = _write_csv(tmp_path / "runs.csv", RUN_HEADER, rows)
    out = plot_planning_times(runs, tmp_path / "figs" / "times.png")
    _assert_png(out)
    assert paper_time_s("A1_table_high_mu", "GT+SF(T)") == 177.0
    assert paper_time_s("nut_one_arm", "FN+WF") is None


def test_robustness_plot_with_infinite_costs(tmp_path):
    header = ["domain", "group", "series", "x", "x_unit", "cost", "probability", "worst"]
    rows = []
    for x in (0.0, 20.0, 40.0):
        rows.append(["bottle", "twist", "GT", x, "N", 0.01 * x, 1.0, ""])
        rows.append(["bottle", "twist", "FT", x, "N", "inf" if x < 40 else 2.3, 0.0 if x < 40 else 0.1, "fingertips"])
        rows.append(["bottle", "fixture", "SF(M)", x, "N", 1.0 / (1 + x), 0.5, ""])
    for m in (0.5, 2.0, 4.5):
        rows.append(["nut", "nut", "grasp", m, "kg", 0.1 * m, 0.9, ""])
        rows.append(["nut", "nut", "weight fixture", m, "kg", "inf" if m < 1 else 0.5, 0.6, ""])
    table = _write_csv(tmp_path / "robustness.csv", header, rows)
    out = plot_robustness(table, tmp_path / "robustness.png")
    _assert_png(out)
    assert mpimg.imread(out).shape[1] > 2 * mpimg.imread(out).shape[0]  # three panels side by side
