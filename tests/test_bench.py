"""The benchmark runner and ``twosr-mpc bench``: rows, files, resuming, executors, bad input.

A tiny suite of rigid-only drives (no reshaping) keeps every run to about a second.
"""

from __future__ import annotations

import csv
import json
from concurrent.futures import ThreadPoolExecutor

import pytest

import twosr_mpc.analysis.bench as bench
from twosr_mpc.analysis.bench import COLUMNS, BenchRun, TqdmProgress, run_bench, summarise
from twosr_mpc.config.suites import load_suite
from twosr_mpc.errors import InputError
from twosr_mpc.loop.result import SUMMARY_KEYS, RunResult

#: The columns that time the run (they differ from one run of the same task to the next).
TIMED = ("wall_s", "compute_p50_s", "compute_p95_s", "compute_max_s", "compute_p999_s",
         "plan_age_p50_s", "plan_age_max_s", "modes_latency_max_s", "motion_latency_max_s")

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


def untimed(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMED} for r in rows]


@pytest.mark.closed_loop
def test_cli_bench_end_to_end_then_resumes(cli, tmp_path, suite_file, monkeypatch):
    out = tmp_path / "out"  # does not exist yet: created
    args = ("bench", "--suite", str(suite_file), "--out", str(out))  # the default planners
    code, stdout, err = cli(*args)
    assert code == 0, err
    rows = jsonl_rows(out / "runs.jsonl")
    assert len(rows) == 6
    assert {(r["task"], r["planner"]) for r in rows} == {
        (t, p) for t in ("drive-x", "drive-y") for p in ("greedy", "greedy-weighted", "mpc")}
    assert all(r["success"] and r["status"] == "reached" for r in rows)
    assert all(r["task_time_s"] > 0 and r["lower_bound_s"] > 0 for r in rows)
    assert all(r["ratio_to_bound"] >= 1.0 - 1e-9 for r in rows)
    with (out / "runs.csv").open(newline="") as fh:
        table = list(csv.reader(fh))
    assert tuple(table[0]) == COLUMNS
    assert len(table) == 1 + 6 and all(len(line) == len(COLUMNS) for line in table)
    summary = (out / "summary.md").read_text()
    assert summary.count("\n| greedy |") == 1 and summary.count("\n| mpc |") == 1
    # the bench charges compute in simulated time by default (--no-realtime: free compute)
    assert all(r["realtime"] and "|realtime|" in r["key"] for r in rows)
    assert "| greedy | exact, realtime | 0 | 2 | 100% |" in summary
    assert "| greedy-weighted | exact, realtime | 0 | 2 | 100% |" in summary
    assert "| all | faster greedy | 2 |" in summary  # the MPC against each baseline
    assert summary in stdout  # the table is printed at the end
    assert "[6/6] " in err and ": reached " in err  # progress lines on stderr
    for png in ("time_cdf.png", "paired_scatter.png", "paired_bars.png", "compute_hist.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # second call: every run is finished, none runs again, the files stay the same size
    calls = []
    monkeypatch.setattr(bench, "run_one", lambda *a: calls.append(a) or pytest.fail("ran"))
    code, stdout2, err2 = cli(*args)
    assert code == 0, err2
    assert calls == []
    assert len(jsonl_rows(out / "runs.jsonl")) == 6
    assert "skipping 6 finished runs" in err2
    assert (out / "summary.md").read_text() == summary


@pytest.mark.closed_loop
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


@pytest.mark.closed_loop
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
    # the tables only: the pictures are the command line's (viz.bench_plots.write_plots)
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [
        "runs.csv", "runs.jsonl", "summary.md"]


@pytest.mark.closed_loop
def test_row_is_the_results_own_summary(monkeypatch, suite_file, robot):
    """run_one takes its row from RunResult.summary, adding only the run's key, seed, slip,
    true robot (variation, oracle), sensors and the lower bound."""
    seen = []
    real = RunResult.summary
    monkeypatch.setattr(RunResult, "summary", lambda self: seen.append(self) or real(self))
    run = BenchRun(load_suite(suite_file, robot).tasks[0], "greedy", 3, slip=0.01)
    row = bench.run_one(run)
    [res] = seen
    assert tuple(row) == COLUMNS
    summary = real(res)
    assert {k: row[k] for k in summary if k in COLUMNS} == {
        k: v for k, v in summary.items() if k in COLUMNS}
    assert set(COLUMNS) - set(SUMMARY_KEYS) == {"key", "seed", "slip", "variation", "oracle",
                                                "sensors", "lower_bound_s", "ratio_to_bound"}
    assert row["variation"] is None and row["oracle"] is False and row["sensors"] == "ideal"
    assert row["part_molten_moves"] == 0
    assert (row["key"], row["seed"], row["slip"]) == (run.key, 3, 0.01)
    assert row["wall_s"] == res.wall_s > 0 and row["success"]
    assert row["ratio_to_bound"] == row["task_time_s"] / row["lower_bound_s"]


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


def test_stderr_progress_is_one_tqdm_bar(capsys):
    assert isinstance(bench.stderr_progress, TqdmProgress)
    progress = TqdmProgress()
    progress("[1/3] skipping 1 finished runs (out/runs.jsonl)")
    bar = progress.bar
    assert bar is not None and (bar.n, bar.total) == (1, 3)
    progress("[2/3] a greedy seed 0: reached 1.0 s")
    progress("Traceback (most recent call last):\n  boom")  # not counted: written as it is
    assert progress.bar is bar and bar.n == 2
    progress("[3/3] b greedy seed 0: FAILED (max_time)")
    assert progress.bar is None  # closed at the total
    err = capsys.readouterr().err
    lines = [line.split("\r")[-1] for line in err.splitlines()]
    for text in ("[1/3] skipping 1 finished runs (out/runs.jsonl)",
                 "[2/3] a greedy seed 0: reached 1.0 s", "Traceback (most recent call last):",
                 "[3/3] b greedy seed 0: FAILED (max_time)"):
        assert text in lines  # each on a line of its own, above the bar
    assert "bench: 100%" in err and "3/3 [" in err  # the bar, finished

    # a second sweep (a new total) gets a new bar
    progress("[1/2] c mpc seed 0: reached 2.0 s")
    assert progress.bar is not None and progress.bar.total == 2
    progress.close()
    assert progress.bar is None


def test_run_bench_closes_the_progress_at_the_end(tmp_path, suite_file, robot, monkeypatch):
    class Spy(list):
        closed = 0

        def __call__(self, line):
            self.append(line)

        def close(self):
            self.closed += 1

    task = load_suite(suite_file, robot).tasks[0]
    monkeypatch.setattr(bench, "run_one", lambda run, path: pytest.fail("must not run"))
    spy = Spy()
    (tmp_path / "runs.jsonl").write_text(json.dumps({"key": BenchRun(task, "greedy").key,
                                                     "task": task.name, "planner": "greedy",
                                                     "seed": 0, "model": "exact", "slip": 0.0,
                                                     "success": True, "task_time_s": 1.0}) + "\n")
    run_bench([BenchRun(task, "greedy")], None, tmp_path, progress=spy)
    assert spy == [f"[1/1] skipping 1 finished runs ({tmp_path / 'runs.jsonl'})"]
    assert spy.closed == 1

    def interrupted(run, path):
        raise KeyboardInterrupt

    monkeypatch.setattr(bench, "run_one", interrupted)
    with pytest.raises(KeyboardInterrupt, match="^$"):
        run_bench([BenchRun(task, "mpc")], None, tmp_path, progress=spy)
    assert spy.closed == 2  # closed on the way out too


# --------------------------------------------------------------------------------------------
# dask.distributed, for real: a LocalCluster of one worker thread in this process


@pytest.fixture(scope="module")
def dask_cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        yield cluster


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory, robot):
    """The tiny suite's greedy rows, run here without an executor."""
    path = tmp_path_factory.mktemp("suite") / "tiny.toml"
    path.write_text(TINY_SUITE)
    runs = [BenchRun(t, "greedy") for t in load_suite(path, robot).tasks]
    return path, runs, run_bench(runs, None, tmp_path_factory.mktemp("local"))


@pytest.mark.closed_loop
def test_dask_executor_gives_the_rows_of_a_local_run(tmp_path, dask_cluster, local_rows):
    from distributed import Client

    _, runs, local = local_rows
    with Client(dask_cluster) as client:
        rows = run_bench(runs, client.get_executor(), tmp_path)
    assert [r["key"] for r in rows] == [r.key for r in runs]
    assert untimed(rows) == untimed(local)
    saved = sorted(jsonl_rows(tmp_path / "runs.jsonl"), key=lambda r: r["key"])
    assert untimed(saved) == untimed(sorted(local, key=lambda r: r["key"]))


@pytest.mark.closed_loop
def test_cli_bench_on_a_dask_scheduler(cli, tmp_path, dask_cluster, local_rows):
    suite, _, local = local_rows
    out = tmp_path / "out"
    code, stdout, err = cli("bench", "--suite", str(suite), "--planners", "greedy",
                            "--no-realtime", "--dask", dask_cluster.scheduler_address,
                            "--out", str(out))
    assert code == 0, err
    assert untimed(sorted(jsonl_rows(out / "runs.jsonl"), key=lambda r: r["key"])) == untimed(
        sorted(local, key=lambda r: r["key"]))
    assert "[2/2] " in err and "2 runs, 0 failed" in stdout
    # the pictures, drawn by the command line after the sweep (no paired ones: greedy alone)
    assert sorted(p.name for p in out.iterdir()) == [
        "compute_hist.png", "runs.csv", "runs.jsonl", "summary.md", "time_cdf.png"]


@pytest.mark.closed_loop
def test_dask_scheduler_unreachable_exits_2(cli, tmp_path, suite_file, monkeypatch):
    import dask.distributed

    def refuse(address, timeout):
        raise OSError(f"Timed out trying to connect to {address}")

    monkeypatch.setattr(dask.distributed, "Client", refuse)
    code, _, err = cli("bench", "--suite", str(suite_file), "--dask", "tcp://127.0.0.1:1",
                       "--out", str(tmp_path / "o"))
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--dask: cannot reach a scheduler at 'tcp://127.0.0.1:1'" in err
    assert not (tmp_path / "o").exists()


def test_rebound_takes_the_present_bound_and_keeps_the_rest():
    """A row measured before the bound was sharpened (uniform-028's old hybrid bound, 238 s) is
    judged against the present one: its bound and ratio change, nothing else; a row of a task
    that is not shipped cannot be bounded again."""
    from twosr_mpc.analysis.bench import rebound
    from twosr_mpc.analysis.bounds import task_time_lower_bound
    from twosr_mpc.config.params import load_robot
    from twosr_mpc.config.suites import find_case

    robot = load_robot()
    old = {"task": "uniform-028", "model": "exact", "variation": None, "planner": "mpc",
           "task_time_s": 285.0, "lower_bound_s": 238.0, "ratio_to_bound": 285.0 / 238.0}
    new = rebound(old, robot)
    bound = task_time_lower_bound(find_case("uniform-028", robot), robot).total_s
    assert new["lower_bound_s"] == bound > old["lower_bound_s"]
    assert new["ratio_to_bound"] == pytest.approx(285.0 / bound, rel=1e-12)
    assert {k: v for k, v in new.items() if k not in ("lower_bound_s", "ratio_to_bound")} == {
        k: v for k, v in old.items() if k not in ("lower_bound_s", "ratio_to_bound")}
    assert rebound({**old, "task_time_s": None}, robot)["ratio_to_bound"] is None
    with pytest.raises(InputError, match="no-such-task"):
        rebound({**old, "task": "no-such-task"}, robot)
