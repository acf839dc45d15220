"""The sweep runner (benchmarks.runner) and the sweep CLI (benchmarks.sweep): backends agree, resume,
failures recorded, bad specs rejected before any episode, table metadata (issue 12)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys
from importlib.metadata import version

import pandas as pd
import pytest

from benchmarks import sweep
from benchmarks.runner import SweepInterrupted, Task, order_key, read_table, run_tasks

REPO = pathlib.Path(__file__).resolve().parents[2]

#: a small Braking-v0 spec: 2 roads x 2 systems x 2 seeds = 8 short episodes (8 m/s stops)
SMALL = {
    "sweep": {"env": "friction_env/Braking-v0", "agents": ["no_abs", "pid_ekf"], "seeds": [0, 1],
              "metrics": ["stopping_distance_m", "stop_time_s", "stopped", "mean_slip", "final_mu_hat"]},
    "config": {"max_time_s": 10.0, "v0_mps": 8.0},
    "grid": {"road": [0.3, "snow"]},
}


def _write_spec(path: pathlib.Path, spec: dict) -> pathlib.Path:
    lines = []

    def val(v):
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {val(x)}" for k, x in v.items()) + " }"
        return json.dumps(v)

    for sec, table in spec.items():
        lines.append(f"[{sec}]")
        lines += [f"{k} = {val(v)}" for k, v in table.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def _no_wall(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=["wall_s"]).reset_index(drop=True)


@pytest.fixture(scope="module")
def small_inprocess():
    spec = sweep.load_spec(SMALL)
    return spec, sweep.run_spec(spec, out=None, progress=False)


def test_small_spec_in_process_rows_sorted_by_key(small_inprocess):
    spec, df = small_inprocess
    assert len(df) == 8 and (df["status"] == "ok").all()
    assert list(df.columns[:3]) == ["road", "agent", "seed"]
    keys = [tuple(order_key(v) for v in r) for r in df[["road", "agent", "seed"]].itertuples(index=False)]
    assert keys == sorted(keys) and len(set(keys)) == 8
    # numbers before strings in the mixed road column; mu 0.3 from 8 m/s: about v^2 / (2 mu g) = 10.9 m
    assert list(df["road"][:4]) == [0.3] * 4 and list(df["road"][4:]) == ["snow"] * 4
    assert df["stopped"].all() and df["stopping_distance_m"][:4].between(9.0, 16.0).all()


@pytest.fixture(scope="module")
def cli_tables(tmp_path_factory):
    """The small spec through the CLI in fresh processes: a warm-up run first (a process that
    JIT-compiles a kernel can differ in the last bits from processes loading numba's cache, and
    this process may have compiled them; every process after the warm-up loads the cache), then
    in-process and on 2 local workers. Returns the spec file and the two tables."""
    d = tmp_path_factory.mktemp("cli")
    spec = _write_spec(d / "small.toml", SMALL)

    def cli(out: str, *extra: str) -> pd.DataFrame:
        r = subprocess.run([sys.executable, "-m", "benchmarks", "sweep", str(spec), "--out", str(d / out),
                            "--no-progress", *extra], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        assert "8 episodes (0 errors)" in r.stdout, r.stdout
        return read_table(d / out / "episodes.parquet")[0]

    cli("warmup")
    return spec, cli("inprocess"), cli("workers2", "--workers", "2")


def test_local_two_workers_equal_in_process(cli_tables):
    _spec, one, two = cli_tables
    assert len(one) == 8 and (one["status"] == "ok").all()
    pd.testing.assert_frame_equal(_no_wall(one), _no_wall(two))


@pytest.mark.ray
def test_ray_local_cluster_equals_local(cli_tables, tmp_path):
    pytest.importorskip("ray")
    import ray

    spec, one, _two = cli_tables
    df = sweep.run_spec(sweep.load_spec(spec), out=tmp_path, backend="ray", workers=2, progress=False)
    assert not ray.is_initialized()  # the cluster it started is shut down
    pd.testing.assert_frame_equal(_no_wall(df), _no_wall(one))
    table, meta = read_table(tmp_path / "episodes.parquet")
    pd.testing.assert_frame_equal(_no_wall(table), _no_wall(one))
    assert meta["runs"][-1]["backend"] == "ray" and meta["runs"][-1]["workers"] == 2


def test_resume_after_interruption_equals_uninterrupted(small_inprocess, tmp_path, monkeypatch):
    spec, full = small_inprocess
    out = tmp_path / "run"
    with pytest.raises(SweepInterrupted):
        sweep.run_spec(spec, out=out, progress=False, stop_after=3)
    part, meta = read_table(out / "episodes.parquet")
    assert len(part) == 3 and (part["status"] == "ok").all()  # durably written before the interruption
    assert meta["runs"][-1]["tasks_run"] == 3
    calls = []
    real = sweep.braking_episode
    monkeypatch.setattr(sweep, "braking_episode", lambda **kw: calls.append(kw["seed"]) or real(**kw))
    df = sweep.run_spec(spec, out=out, progress=False)
    assert len(calls) == 5  # only the remaining episodes ran
    pd.testing.assert_frame_equal(_no_wall(df), _no_wall(full))
    table, meta = read_table(out / "episodes.parquet")
    pd.testing.assert_frame_equal(_no_wall(table), _no_wall(full))
    assert [r["tasks_run"] for r in meta["runs"]] == [3, 5]
    assert not (out / "episodes.parquet.journal.jsonl").exists()
    # a third run has nothing left to do
    calls.clear()
    sweep.run_spec(spec, out=out, progress=False)
    assert calls == []


def test_killed_run_journal_is_recovered(tmp_path):
    """A process killed mid-sweep (os._exit: no clean-up) leaves its journal; the next run merges it
    and runs only the rest, ending with the table of an uninterrupted run."""
    table = tmp_path / "t.parquet"
    code = ("from benchmarks.runner import Task, run_tasks\n"
            "ts = [Task('benchmarks.runner:probe', {'i': i, 'n_rows': 2, 'hard_exit': i == 4}, (('i', i),))"
            " for i in range(8)]\n"
            f"run_tasks(ts, table={str(table)!r}, progress=False)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 3, r.stderr
    assert not table.exists() and (tmp_path / "t.parquet.journal.jsonl").exists()
    with open(tmp_path / "t.parquet.journal.jsonl", "a") as f:
        f.write('[{"i": 4, "torn')  # a task's line torn by the kill: that task counts as not run
    tasks = [Task("benchmarks.runner:probe", {"i": i, "n_rows": 2, "hard_exit": False}, (("i", i),)) for i in range(8)]
    with pytest.raises(ValueError, match="other params"):  # the killed run's tasks had hard_exit False too...
        run_tasks([Task("benchmarks.runner:probe", {"i": 0, "n_rows": 3, "hard_exit": False}, (("i", 0),))],
                  table=table, progress=False)
    df = run_tasks(tasks, table=table, progress=False)
    _, meta = read_table(table)
    assert meta["runs"][-1]["tasks_run"] == 4  # tasks 4-7; 0-3 came from the journal
    ref = run_tasks(tasks, progress=False)
    pd.testing.assert_frame_equal(_no_wall(df), _no_wall(ref))
    assert list(df["value"]) == [i * 10 + j for i in range(8) for j in range(2)]


def test_failing_episode_is_recorded_and_the_rest_complete(small_inprocess, tmp_path, monkeypatch):
    spec, full = small_inprocess
    real = sweep.braking_episode

    def flaky(**kw):
        if kw["seed"] == 1 and kw["config"]["road"] == "snow" and kw["config"]["obs_mode"] == "estimated":
            raise RuntimeError("injected episode failure")
        return real(**kw)

    monkeypatch.setattr(sweep, "braking_episode", flaky)
    df = sweep.run_spec(spec, out=tmp_path, progress=False)
    bad = df[df["status"] == "error"]
    assert len(df) == 8 and len(bad) == 1
    assert bad.iloc[0][["road", "agent", "seed"]].tolist() == ["snow", "pid_ekf", 1]
    assert "RuntimeError: injected episode failure" in bad.iloc[0]["error"] and "flaky" in bad.iloc[0]["error"]
    assert pd.isna(bad.iloc[0]["stopping_distance_m"])
    ok = df[df["status"] == "ok"]
    assert ok["error"].isna().all() and ok["stopping_distance_m"].notna().all()
    # a rerun retries the errored episode only
    monkeypatch.setattr(sweep, "braking_episode", real)
    df2 = sweep.run_spec(spec, out=tmp_path, progress=False)
    _, meta = read_table(tmp_path / "episodes.parquet")
    assert meta["runs"][-1]["tasks_run"] == 1
    pd.testing.assert_frame_equal(_no_wall(df2), _no_wall(full))


def test_failing_task_in_a_process_pool_is_recorded():
    tasks = [Task("benchmarks.runner:probe", {"i": i, "fail": i == 2}, (("i", i),)) for i in range(5)]
    df = run_tasks(tasks, workers=2, progress=False)
    assert df["status"].tolist() == ["ok", "ok", "error", "ok", "ok"]
    assert "ValueError: probe 2: injected failure" in df["error"][2]
    assert df["value"].tolist()[:2] == [0, 10] and pd.isna(df["value"][2])


def _bad(tmp_path, spec: dict, monkeypatch) -> str:
    """Run the CLI on a bad spec: the SystemExit message, after proving no episode ran."""
    calls = []
    monkeypatch.setattr(sweep, "braking_episode", lambda **kw: calls.append(1))
    monkeypatch.setattr(sweep, "following_episode", lambda **kw: calls.append(1))
    monkeypatch.setattr(sweep, "run_tasks", lambda *a, **kw: calls.append("run_tasks"))
    from benchmarks.__main__ import main

    p = _write_spec(tmp_path / "bad.toml", spec)
    with pytest.raises(SystemExit) as e:
        main(["sweep", str(p), "--out", str(tmp_path / "out")])
    assert calls == [] and not (tmp_path / "out").exists()
    return str(e.value)


def _with(**sections) -> dict:
    spec = json.loads(json.dumps(SMALL))
    for sec, upd in sections.items():
        if upd is None:
            spec.pop(sec)
        else:
            spec[sec] = {**spec.get(sec, {}), **upd}
    return spec


@pytest.mark.parametrize("spec, expected", [
    (_with(grid={"surfac": ["snow"]}), "grid.surfac: unknown config key of friction_env/Braking-v0; allowed: ["),
    (_with(config={"v0_mpss": 8.0}), "config.v0_mpss: unknown config key of friction_env/Braking-v0"),
    (_with(sweep={"agents": ["no_abs", "pid_ekff"]}), "sweep.agents[1]: unknown agent 'pid_ekff' of "
                                                      "friction_env/Braking-v0; allowed: ['abs', "),
    (_with(grid={"road": []}), "grid.road: empty list"),
    (_with(grid=None), "grid: missing [grid] table"),
    ({**_with(), "grid": {}}, "grid: empty"),
    (_with(sweep={"env": "friction_env/Brakin-v0"}), "sweep.env: unknown env id 'friction_env/Brakin-v0'; allowed: "),
    (_with(sweep={"metrics": ["stopping_distance"]}), "sweep.metrics[0]: unknown metric 'stopping_distance'"),
    (_with(sweep={"seeds": []}), "sweep.seeds: empty"),
    (_with(sweep={"seeds": {"start": 0, "count": 0}}), "sweep.seeds.count: 0"),
    (_with(sweep={"seeds": [0, "1"]}), "sweep.seeds[1]: expected an integer >= 0, got str"),
    (_with(grid={"road": "snow"}), "grid.road: expected a list of values, got str"),
    (_with(grid={"road": [[0.3, 0.5]]}), "grid.road[0]: list [0.3, 0.5] is not a scalar"),
    (_with(grid={"obs_mode": ["oracle"]}), "grid.obs_mode: fixed by the agents of friction_env/Braking-v0"),
    (_with(grid={"road": [0.3, 7.0]}), "grid point (road=7.0), agent 'no_abs': ConfigError: "),
    (_with(grid={"max_time_s": [10.0]}), "grid.max_time_s: also in [config]"),
    (_with(extra={"x": 1}), "extra: unknown section"),
])
def test_bad_spec_fails_before_any_episode_naming_the_key(tmp_path, monkeypatch, spec, expected):
    msg = _bad(tmp_path, spec, monkeypatch)
    assert expected in msg, msg


def test_following_spec_validation_names_the_key():
    spec = {"sweep": {"env": "friction_env/Following-v0", "agents": ["idm"], "seeds": [0]},
            "grid": {"surfac": ["snow"]}}
    with pytest.raises(sweep.SpecError, match=r"^grid\.surfac: unknown config key of friction_env/Following-v0; "
                                              r"allowed: \[.*'road'.*'scenario'"):
        sweep.load_spec(spec)
    spec["grid"] = {"scenario": ["ccrs", "ccrz"]}
    with pytest.raises(sweep.SpecError, match=r"grid point \(scenario='ccrz'\), agent 'idm': ConfigError: scenario"):
        sweep.load_spec(spec)
    assert sweep.load_spec({**spec, "grid": {"scenario": ["ccrs"]}}).metrics == sweep.FOLLOWING_METRICS


def test_parquet_metadata_carries_spec_version_commit(tmp_path):
    p = _write_spec(tmp_path / "s.toml", _with(grid={"road": [0.3]}, sweep={"agents": ["no_abs"], "seeds": [0]}))
    from benchmarks.__main__ import main

    assert main(["sweep", str(p), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    df, meta = read_table(tmp_path / "out" / "episodes.parquet")
    assert len(df) == 1 and df["status"][0] == "ok"
    import tomllib

    assert meta["metadata"]["spec"] == tomllib.loads(p.read_text())
    assert meta["metadata"]["spec_path"] == str(p) and meta["metadata"]["env"] == "friction_env/Braking-v0"
    assert meta["version"] == version("friction_env")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True)
    assert meta["git_commit"] == (head.stdout.strip() if head.returncode == 0 else "unknown")
    assert meta["run_date"].startswith("20") and meta["key_columns"] == ["road", "agent", "seed"]
    import pyarrow.parquet as pq

    raw = pq.read_schema(tmp_path / "out" / "episodes.parquet").metadata[b"friction_env"]
    assert json.loads(raw)["metadata"]["spec"]["sweep"]["env"] == "friction_env/Braking-v0"


def test_mixed_type_keys_round_trip_and_sort(tmp_path):
    keys = [0.3, "snow", 1, None, True, "ice", 0.05]
    tasks = [Task("benchmarks.runner:probe", {"i": i}, (("road", k), ("i", i))) for i, k in enumerate(keys)]
    df = run_tasks(tasks, table=tmp_path / "t.parquet", progress=False)
    assert df["road"].tolist()[:1] == [None] and df["road"].tolist()[1:] == [True, 0.05, 0.3, 1, "ice", "snow"]
    t, meta = read_table(tmp_path / "t.parquet")
    assert meta["json_columns"] == ["road"]
    pd.testing.assert_frame_equal(_no_wall(t), _no_wall(df))
    with pytest.raises(ValueError, match="duplicate task key"):
        run_tasks(tasks + tasks[:1], progress=False)


def test_non_scalar_row_value_is_the_tasks_error():
    df = run_tasks([Task("benchmarks.runner:probe_value", {"value": [1, 2]}, (("i", 0),)),
                    Task("benchmarks.runner:probe_value", {"value": 2.5}, (("i", 1),))], progress=False)
    assert df["status"].tolist() == ["error", "ok"]
    assert "column 'value': list value [1, 2] is not a scalar" in df["error"][0]


def test_ray_missing_is_a_clear_error(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ray(name, *a, **kw):
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real_import(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_ray)
    with pytest.raises(ImportError, match=r"pip install 'friction_env\[ray\]'"):
        run_tasks([Task("benchmarks.runner:noop", {}, (("i", 0),))], backend="ray", progress=False)


def test_mu_calibration_through_the_runner_pool_equals_in_process(tmp_path):
    """Item 2: a benchmark's grid through run_tasks gives the same records on 2 workers (both in
    fresh processes after a warm-up run: its kernels are not the sweep's)."""
    out = {}
    for name, extra in (("warmup", []), ("a", []), ("b", ["--workers", "2"])):
        out[name] = tmp_path / f"{name}.json"
        r = subprocess.run([sys.executable, "-m", "benchmarks", "mu_calibration", "--runs", "2", "--json",
                            str(out[name]), *extra], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
    ja, jb = (json.loads(out[k].read_text()) for k in ("a", "b"))
    for k in ("machine", "wall_s"):
        ja.pop(k), jb.pop(k)
    assert ja == jb and len(ja["records"]["after"]) == 2
