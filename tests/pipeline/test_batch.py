"""Batches: one plan per log, bad logs reported and skipped, re-runs, interruption, Ray."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ecgrasp.batch import BatchJob, JobSettings, expand_inputs, make_jobs, run_batch
from ecgrasp.errors import ConfigError
from ecgrasp.place.plan import validate_plan

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, simulated_logs):
    """Four simulated logs and one corrupt one in a directory."""
    d = tmp_path_factory.mktemp("dataset")
    for p in simulated_logs[:4]:
        (d / p.name).symlink_to(p)
    (d / "corrupt.mcap").write_bytes(b"\x89MCAP0\r\n" + os.urandom(3000))
    return d


def _settings(**kw) -> JobSettings:
    base = dict(
        config_path=None,
        overrides={"pipeline": {"fuse": 1}},
        target="id:1",
        frame=None,
        detect=False,
        overwrite=False,
    )
    base.update(kw)
    return JobSettings(**base)


def test_directory_expands_to_its_logs_and_rosbag2_dirs(tmp_path):
    (tmp_path / "a.mcap").write_bytes(b"")
    (tmp_path / "b.bag").write_bytes(b"")
    (tmp_path / "notes.txt").write_text("x")
    bag2 = tmp_path / "run1"
    bag2.mkdir()
    (bag2 / "metadata.yaml").write_text("x")
    names = [p.name for p in expand_inputs([tmp_path])]
    assert names == ["a.mcap", "b.bag", "run1"]
    assert [p.name for p in expand_inputs([bag2])] == ["run1"]
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match=r"no \.mcap/\.bag logs"):
        expand_inputs([empty])


def test_two_logs_with_one_plan_name_are_refused(tmp_path):
    with pytest.raises(ConfigError, match="would both write"):
        make_jobs([Path("x/a.mcap"), Path("y/a.mcap")], tmp_path)


def test_batch_plans_every_good_log_and_reports_the_corrupt_one(tmp_path, dataset):
    out = tmp_path / "plans"
    r = subprocess.run(
        [
            ECGRASP,
            "place",
            str(dataset),
            "-o",
            str(out),
            "-t",
            "id:1",
            "--no-detect",
            "--fuse",
            "1",
            "--jobs",
            "2",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 1, r.stderr
    lines = [json.loads(x) for x in r.stdout.splitlines()]
    assert len(lines) == 5
    bad = [x for x in lines if x["status"] == "error"]
    assert [Path(x["input"]).name for x in bad] == ["corrupt.mcap"]
    assert "corrupt" in bad[0]["reason"] or "MCAP" in bad[0]["reason"]
    plans = sorted(out.glob("*.plan.json"))
    assert len(plans) == 4
    for p in plans:
        validate_plan(json.loads(p.read_text()))
    assert not list(out.glob(".*.part"))
    assert "5 logs:" in r.stderr and "1 error" in r.stderr
    # a second run skips the up-to-date plans and only retries the corrupt log
    r2 = subprocess.run(
        [
            ECGRASP,
            "place",
            str(dataset),
            "-o",
            str(out),
            "-t",
            "id:1",
            "--no-detect",
            "--fuse",
            "1",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    statuses = sorted(json.loads(x)["status"] for x in r2.stdout.splitlines())
    assert statuses == ["error", "skipped", "skipped", "skipped", "skipped"]


def test_interrupted_batch_leaves_only_complete_plans_and_resumes(tmp_path, simulated_logs):
    out = tmp_path / "plans"
    args = [
        ECGRASP,
        "place",
        *map(str, simulated_logs),
        "-o",
        str(out),
        "-t",
        "id:1",
        "--no-detect",
        "--fuse",
        "1",
    ]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not list(out.glob("*.plan.json")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    done = sorted(out.glob("*.plan.json"))
    assert 1 <= len(done) < len(simulated_logs)
    for p in done:
        validate_plan(json.loads(p.read_text()))
    assert not list(out.glob(".*.part"))
    r = subprocess.run([*args, "--json"], capture_output=True, text=True, timeout=600)
    statuses = [json.loads(x)["status"] for x in r.stdout.splitlines()]
    assert statuses.count("skipped") == len(done)
    assert len(list(out.glob("*.plan.json"))) == len(simulated_logs)


def test_ray_executor_on_a_local_ray_instance(tmp_path, simulated_logs):
    pytest.importorskip("ray")
    jobs = make_jobs(simulated_logs[:2], tmp_path)
    recs = run_batch(jobs, _settings(), workers=2, executor="ray")
    assert [r["status"] for r in recs] != ["error", "error"]
    assert all(
        r["status"] in ("ok", "no_interference", "infeasible", "target_not_found") for r in recs
    ), recs
    for j in jobs:
        validate_plan(json.loads(Path(j.output).read_text()))


def test_in_process_batch_returns_records_in_job_order(tmp_path, simulated_logs):
    missing = BatchJob(str(tmp_path / "missing.mcap"), str(tmp_path / "missing.plan.json"))
    jobs = [*make_jobs(simulated_logs[:2], tmp_path), missing]
    seen = []
    recs = run_batch(jobs, _settings(), on_result=seen.append)
    assert [Path(r["input"]).name for r in recs] == [Path(j.input).name for j in jobs]
    assert recs[2]["status"] == "error" and "does not exist" in recs[2]["reason"]
    assert len(seen) == 3
