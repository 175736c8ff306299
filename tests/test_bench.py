"""The benchmark runner and ``twosr-mpc bench``: rows, files, resuming, executors, bad input.

A tiny suite of rigid-only drives (no reshaping) keeps every run to about a second.
"""

from __future__ import annotations

import csv
import json
from concurrent.futures import ThreadPoolExecutor

import pytest

import twosr_mpc.analysis.bench as bench
from twosr_mpc.analysis.bench import COLUMNS, BenchRun, run_bench, summarise
from twosr_mpc.config.suites import load_suite

TINY_SUITE = """\
name = "tiny"

[[task]]
name = "drive-x"
start = [0.25, 0.25, 0.0, 10.0, -5.0]
target = [0.27, 0.25, 0.1, 10.0, -5.0]

[[task]]
name = "drive-y"
start = [0.25, 0.25, 0.0, 0.0, 0.0]
target = [0.25, 0.23, -0.1, 0.0, 0.0]
"""


@pytest.fixture
def suite_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SUITE)
    return path


def jsonl_rows(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_cli_bench_end_to_end_then_resumes(cli, tmp_path, suite_file, monkeypatch):
    out = tmp_path / "out"  # does not exist yet: created
    args = ("bench", "--suite", str(suite_file), "--planners", "greedy,mpc", "--out", str(out))
    code, stdout, err = cli(*args)
    assert code == 0, err
    rows = jsonl_rows(out / "runs.jsonl")
    assert len(rows) == 4
    assert {(r["task"], r["planner"]) for r in rows} == {
        (t, p) for t in ("drive-x", "drive-y") for p in ("greedy", "mpc")}
    assert all(r["success"] and r["status"] == "reached" for r in rows)
    assert all(r["task_time_s"] > 0 and r["lower_bound_s"] > 0 for r in rows)
    assert all(r["ratio_to_bound"] >= 1.0 - 1e-9 for r in rows)
    with (out / "runs.csv").open(newline="") as fh:
        table = list(csv.reader(fh))
    assert tuple(table[0]) == COLUMNS
    assert len(table) == 1 + 4 and all(len(line) == len(COLUMNS) for line in table)
    summary = (out / "summary.md").read_text()
    assert summary.count("\n| greedy |") == 1 and summary.count("\n| mpc |") == 1
    assert "| greedy | exact | 0 | 2 | 100% |" in summary
    assert summary in stdout  # the table is printed at the end
    assert "[4/4] " in err and ": reached " in err  # progress lines on stderr
    for png in ("time_cdf.png", "paired_scatter.png", "paired_bars.png", "compute_hist.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # second call: every run is finished, none runs again, the files stay the same size
    calls = []
    monkeypatch.setattr(bench, "run_one", lambda *a: calls.append(a) or pytest.fail("ran"))
    code, stdout2, err2 = cli(*args)
    assert code == 0, err2
    assert calls == []
    assert len(jsonl_rows(out / "runs.jsonl")) == 4
    assert "skipping 4 finished runs" in err2
    assert (out / "summary.md").read_text() == summary


def test_resume_runs_only_missing_and_survives_torn_line(tmp_path, suite_file, robot,
                                                         monkeypatch):
    tasks = load_suite(suite_file, robot).tasks
    runs = [BenchRun(t, "greedy") for t in tasks]
    first = run_bench(runs[:1], None, tmp_path)
    assert len(first) == 1
    with (tmp_path / "runs.jsonl").open("a") as fh:
        fh.write('{"key": "torn')  # a sweep killed while writing its last line
    calls = []
    real = bench.run_one
    monkeypatch.setattr(bench, "run_one", lambda run, path: calls.append(run) or real(run, path))
    lines = []
    rows = run_bench(runs, None, tmp_path, progress=lines.append)
    assert [c.key for c in calls] == [runs[1].key]
    assert [r["key"] for r in rows] == [r.key for r in runs]
    assert rows[0] == first[0]
    assert len(jsonl_rows_tolerant(tmp_path / "runs.jsonl")) == 2
    assert lines[0].startswith("[1/2] skipping 1 finished")
    assert lines[-1].startswith("[2/2] drive-y greedy seed 0: reached ")


def jsonl_rows_tolerant(path) -> list[dict]:
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def test_thread_pool_executor_and_seeds(tmp_path, suite_file, robot):
    task = load_suite(suite_file, robot).tasks[0]
    runs = [BenchRun(task, p, seed, "exact", 0.05) for p in ("greedy", "mpc") for seed in (0, 1)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        rows = run_bench(runs, pool, tmp_path / "o")
    assert [r["key"] for r in rows] == [r.key for r in runs]  # in the order asked
    assert len({r.key for r in runs}) == 4
    assert all(r["success"] and r["slip"] == 0.05 for r in rows)
    assert {r["seed"] for r in rows} == {0, 1}
    assert len(jsonl_rows(tmp_path / "o" / "runs.jsonl")) == 4
    assert (tmp_path / "o" / "runs.csv").is_file()


def test_key_is_stable_and_tracks_the_task(robot, suite_file):
    a, b = load_suite(suite_file, robot).tasks
    assert BenchRun(a, "mpc").key == BenchRun(a, "mpc", 0, "exact", 0.0).key
    assert BenchRun(a, "mpc").key.startswith("drive-x|mpc|exact|seed=0|slip=0.0|")
    renamed_b = type(b)(a.name, b.start, b.target)  # same name, other definition
    keys = {BenchRun(a, "mpc").key, BenchRun(renamed_b, "mpc").key, BenchRun(a, "greedy").key,
            BenchRun(a, "mpc", 1).key, BenchRun(a, "mpc", slip=0.1).key,
            BenchRun(a, "mpc", model="paper").key}
    assert len(keys) == 6


def test_summarise_pairs_with_greedy_and_handles_failures():
    def row(task, planner, t, ok=True, seed=0):
        return {"task": task, "planner": planner, "seed": seed, "model": "exact", "slip": 0.0,
                "success": ok, "task_time_s": t if ok else None,
                "ratio_to_bound": t / 100 if ok else None, "switches": 2,
                "heater_energy_j": 500.0, "compute_p95_s": 0.002}

    rows = [row("a", "greedy", 200.0), row("a", "mpc", 100.0), row("b", "greedy", 400.0),
            row("b", "mpc", 300.0), row("c", "greedy", 0, ok=False), row("c", "mpc", 50.0)]
    text = summarise(rows)
    mpc = next(line for line in text.splitlines() if line.startswith("| mpc |"))
    cells = [c.strip() for c in mpc.strip("|").split("|")]
    # runs, success, median, mean, ratio to greedy (a and b only), median ratio to bound
    assert cells[3:9] == ["3", "100%", "100.0", "150.0", "0.625", "1.000"]
    greedy = next(line for line in text.splitlines() if line.startswith("| greedy |"))
    assert "| 3 | 67% |" in greedy


def test_bench_malformed_suite_exits_2(cli, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[[task]]\nname = "x"\nstart = [0, 0, 0, 0, 0]\n')
    out = tmp_path / "out"
    code, _, err = cli("bench", "--suite", str(bad), "--out", str(out))
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "bad.toml" in err and "missing key 'target'" in err
    assert not out.exists()  # nothing written on bad input


def test_bench_unknown_planner_exits_2(cli, tmp_path, suite_file):
    code, _, err = cli("bench", "--suite", str(suite_file), "--planners",
                           "greedy,oracle", "--out", str(tmp_path / "o"))
    assert code == 2
    assert "unknown planner 'oracle'" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(("extra", "message"), [
    (("--seeds", "0"), "--seeds must be >= 1"),
    (("-j", "0"), "-j must be >= 1"),
    (("--slip", "nan"), "--slip must be"),
    (("--planners", " , "), "--planners needs at least one"),
])
def test_bench_bad_numbers_exit_2(cli, tmp_path, suite_file, extra, message):
    code, _, err = cli("bench", "--suite", str(suite_file),
                           "--out", str(tmp_path / "o"), *extra)
    assert code == 2 and message in err


def test_bench_out_parent_missing_exits_2(cli, tmp_path, suite_file):
    code, _, err = cli("bench", "--suite", str(suite_file),
                           "--out", str(tmp_path / "no" / "such"))
    assert code == 2 and "does not exist" in err
    path = tmp_path / "file"
    path.write_text("")
    code, _, err = cli("bench", "--suite", str(suite_file), "--out", str(path))
    assert code == 2 and "is not a directory" in err


def test_dask_without_the_extra_is_a_clear_error(cli, tmp_path, monkeypatch):
    """dask is an optional extra: without it --dask exits 2 and says how to get it."""
    import builtins

    real_import = builtins.__import__

    def no_dask(name, *args, **kwargs):
        if name.startswith("dask"):
            raise ImportError("no dask here")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_dask)
    suite = tmp_path / "s.toml"
    suite.write_text('[[task]]\nname = "a"\nstart = [0,0,0,0,0]\ntarget = [0.01,0,0,0,0]\n')
    code, _, err = cli("bench", "--suite", str(suite), "--dask", "tcp://127.0.0.1:1",
                           "--out", str(tmp_path / "o"))
    assert code == 2
    assert "--dask needs the optional extra: pip install 'twosr_mpc[dask]'" in err
    assert not (tmp_path / "o").exists()  # nothing written


def test_progress_bar_on_stderr(capsys):
    from twosr_mpc.analysis.bench import BAR_WIDTH, progress_bar, stderr_progress

    assert progress_bar(0, 4) == "|" + "-" * BAR_WIDTH + "|   0%"
    assert progress_bar(4, 4) == "|" + "#" * BAR_WIDTH + "| 100%"
    assert progress_bar(1, 2).count("#") == BAR_WIDTH // 2
    stderr_progress("[1/2] a greedy seed 0: reached 1.0 s")
    stderr_progress("no count")
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("|" + "#" * (BAR_WIDTH // 2)) and err[0].endswith("reached 1.0 s")
    assert err[1] == "no count"


def test_write_plots_leaves_out_bars_for_many_tasks(tmp_path):
    """Past PAIRED_BARS_MAX_TASKS tasks only the scatter shows the pairs."""
    def rows(n):
        return [{"task": f"t{i}", "planner": p, "seed": 0, "success": True,
                 "task_time_s": 100.0 + i + (50.0 if p == "greedy" else 0.0),
                 "compute_p95_s": 1e-3} for i in range(n) for p in ("mpc", "greedy")]

    few, many = tmp_path / "few", tmp_path / "many"
    few.mkdir()
    many.mkdir()
    assert "paired_bars.png" in bench.write_plots(rows(bench.PAIRED_BARS_MAX_TASKS), few)
    written = bench.write_plots(rows(bench.PAIRED_BARS_MAX_TASKS + 1), many)
    assert sorted(written) == ["compute_hist.png", "paired_scatter.png", "time_cdf.png"]
    assert sorted(p.name for p in many.iterdir()) == sorted(written)
