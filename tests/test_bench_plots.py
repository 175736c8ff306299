"""The benchmark plots: valid, non-blank PNGs; bad rows raise and write nothing."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from twosr_mpc.viz import bench_plots
from twosr_mpc.viz.bench_plots import (
    plot_compute_hist,
    plot_paired_bars,
    plot_paired_scatter,
    plot_time_cdf,
    write_plots,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
PLOTS = [plot_time_cdf, plot_paired_bars, plot_paired_scatter, plot_compute_hist]
PAIRED = [plot_paired_bars, plot_paired_scatter]


def _rows() -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for t in range(5):
        for planner, scale, p95 in (("mpc", 200.0, 5e-4), ("greedy", 600.0, 2e-5)):
            for seed in range(3):
                failed = (planner == "greedy" and t == 3) or (planner == "mpc" and t == 4
                                                               and seed == 0)
                rows.append({
                    "task": f"task-{t}", "planner": planner, "seed": seed,
                    "success": not failed,
                    "task_time_s": None if failed else float(scale * rng.uniform(0.5, 1.5)),
                    "compute_p95_s": float(p95 * rng.uniform(0.5, 3.0)),
                    "status": "max_time" if failed else "reached",
                })
    rows.append({"task": "task-0", "planner": "mpc", "seed": 9, "success": False,
                 "task_time_s": None, "compute_p95_s": None, "status": "error: boom"})
    return rows


def _assert_png(path):
    assert path.read_bytes()[:8] == PNG_MAGIC
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and img.shape[2] in (3, 4)
    rgb = img[..., :3]
    assert rgb.std() > 0.01  # not blank
    assert (rgb < 0.5).any() and (rgb > 0.9).any()


@pytest.mark.parametrize("plot", PLOTS)
@pytest.mark.closed_loop
def test_writes_valid_nonblank_png(plot, tmp_path):
    path = tmp_path / f"{plot.__name__}.png"
    plot(_rows(), path)
    _assert_png(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temporary left


@pytest.mark.parametrize("plot", PLOTS)
def test_empty_rows_raise_and_write_nothing(plot, tmp_path):
    path = tmp_path / "x.png"
    with pytest.raises(ValueError, match="rows is empty"):
        plot([], path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("plot", PLOTS)
@pytest.mark.parametrize("key", ["task", "planner", "seed", "success", "task_time_s",
                                 "compute_p95_s"])
def test_missing_key_raises_and_writes_nothing(plot, key, tmp_path):
    rows = _rows()
    del rows[4][key]
    path = tmp_path / "x.png"
    with pytest.raises(ValueError, match=f"row 4 has no '{key}'"):
        plot(rows, path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("plot", PLOTS)
def test_existing_file_kept_on_bad_input(plot, tmp_path):
    path = tmp_path / "x.png"
    path.write_bytes(b"old")
    rows = _rows()
    rows[0]["task_time_s"] = None  # a success without a time
    with pytest.raises(ValueError, match="row 0: a successful run needs a finite 'task_time_s'"):
        plot(rows, path)
    assert path.read_bytes() == b"old" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("plot", PAIRED)
def test_paired_plots_need_both_planners(plot, tmp_path):
    rows = [r for r in _rows() if r["planner"] == "mpc"]
    with pytest.raises(ValueError, match="no rows of planner 'greedy'"):
        plot(rows, tmp_path / "x.png")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("plot", PAIRED)
def test_paired_plots_need_a_common_seed(plot, tmp_path):
    rows = [dict(r, seed=r["seed"] + (100 if r["planner"] == "greedy" else 0)) for r in _rows()]
    with pytest.raises(ValueError, match="no task has a seed run by both"):
        plot(rows, tmp_path / "x.png")
    assert list(tmp_path.iterdir()) == []


def test_cdf_all_failed_and_hist_untimed(tmp_path):
    rows = [dict(r, success=False, task_time_s=None) for r in _rows()]
    plot_time_cdf(rows, tmp_path / "cdf.png")
    _assert_png(tmp_path / "cdf.png")
    untimed = [dict(r, compute_p95_s=None) for r in _rows()]
    with pytest.raises(ValueError, match="no row has a positive 'compute_p95_s'"):
        plot_compute_hist(untimed, tmp_path / "h.png")
    assert not (tmp_path / "h.png").exists()


@pytest.mark.closed_loop
def test_write_plots_leaves_out_bars_for_many_tasks(tmp_path):
    """Past PAIRED_BARS_MAX_TASKS tasks only the scatter shows the pairs."""
    def rows(n):
        return [{"task": f"t{i}", "planner": p, "seed": 0, "success": True,
                 "task_time_s": 100.0 + i + (50.0 if p == "greedy" else 0.0),
                 "compute_p95_s": 1e-3} for i in range(n) for p in ("mpc", "greedy")]

    few, many = tmp_path / "few", tmp_path / "many"
    few.mkdir()
    many.mkdir()
    assert sorted(write_plots(rows(bench_plots.PAIRED_BARS_MAX_TASKS), few)) == sorted(
        bench_plots.PLOTS)
    written = write_plots(rows(bench_plots.PAIRED_BARS_MAX_TASKS + 1), many)
    assert sorted(written) == ["compute_hist.png", "paired_scatter.png", "time_cdf.png"]
    assert sorted(p.name for p in many.iterdir()) == sorted(written)
    for name in written:
        _assert_png(many / name)


def test_write_plots_skips_what_cannot_be_drawn(tmp_path):
    """One planner: no paired plots; no timed run: no histogram (the tables still stand)."""
    rows = [{"task": "a", "planner": "greedy", "seed": 0, "success": False,
             "task_time_s": None, "compute_p95_s": None}]
    assert write_plots(rows, tmp_path) == ["time_cdf.png"]
    assert [p.name for p in tmp_path.iterdir()] == ["time_cdf.png"]


@pytest.mark.parametrize("plot", PAIRED)
def test_paired_plots_take_the_per_task_faster_greedy(tmp_path, plot):
    """With both greedy planners the pairs are drawn against the faster one per task; a
    baseline without rows is named in the error."""
    from twosr_mpc.analysis.comparison import FASTER_GREEDY, faster_greedy_rows

    rows = _rows()
    rows += [dict(r, planner="greedy-weighted", task_time_s=r["task_time_s"] * 0.9)
             for r in rows if r["planner"] == "greedy" and r["success"]]
    faster = faster_greedy_rows(rows)
    # the weighted copies are faster wherever greedy reached; task-3, which no greedy reached,
    # keeps Algorithm 1's failure as its baseline
    assert {r["baseline_planner"] for r in faster if r["success"]} == {"greedy-weighted"}
    assert {r["task"] for r in faster if not r["success"]} == {"task-3"}
    plot([*rows, *faster], tmp_path / "p.png", baseline=FASTER_GREEDY)
    _assert_png(tmp_path / "p.png")
    with pytest.raises(ValueError, match="no rows of planner 'faster greedy'"):
        plot(_rows(), tmp_path / "q.png", baseline=FASTER_GREEDY)
    assert not (tmp_path / "q.png").exists()


def test_write_plots_pairs_with_the_weighted_greedy_alone(tmp_path):
    """A sweep of the MPC and the weighted variant alone still gets its paired pictures."""
    rows = [dict(r, planner="greedy-weighted") if r["planner"] == "greedy" else r
            for r in _rows()]
    assert "paired_scatter.png" in write_plots(rows, tmp_path)
