"""Batches: one plan per log, bad logs reported and skipped, re-runs, interruption, Ray."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import ecgrasp
from ecgrasp.batch import (
    PLANNED,
    SAME_MADE_FROM,
    BatchJob,
    JobSettings,
    expand_inputs,
    make_jobs,
    run_batch,
)
from ecgrasp.config import load_config
from ecgrasp.errors import ConfigError
from ecgrasp.place.plan import validate_plan
from ecgrasp.provenance_digest import digest_of, input_identity, made_from, what_changed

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
    digests = {x["input"]: x["digest"] for x in lines if x["status"] != "error"}
    # a second run skips the plans made from the same input, parameters and version, and only
    # retries the corrupt log
    args = [ECGRASP, "place", str(dataset), "-o", str(out), "-t", "id:1", "--no-detect"]
    r2 = subprocess.run(
        [*args, "--fuse", "1", "--json"], capture_output=True, text=True, timeout=600
    )
    lines2 = [json.loads(x) for x in r2.stdout.splitlines()]
    statuses = sorted(x["status"] for x in lines2)
    assert statuses == ["error", "skipped", "skipped", "skipped", "skipped"]
    skipped = [x for x in lines2 if x["status"] == "skipped"]
    assert {x["reason"] for x in skipped} == {SAME_MADE_FROM}
    assert {x["input"]: x["digest"] for x in skipped} == digests
    # a third run with another option plans every log again, and says why
    r3 = subprocess.run(
        [*args, "--fuse", "1", "--dt", "0.2", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    lines3 = [json.loads(x) for x in r3.stdout.splitlines()]
    assert len(lines3) == 5 and all(x["status"] != "skipped" for x in lines3)
    replanned = [x for x in lines3 if x["status"] != "error"]
    assert {x["replan_reason"] for x in replanned} == {
        "parameters changed (configuration.place.dt_m)"
    }
    for p in plans:
        assert json.loads(p.read_text())["parameters"]["dt_m"] == 0.2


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


# ---------------------------------------------------------------------------------------------
# reuse: a plan is skipped only when it was made from the same input, parameters and version


@pytest.fixture
def two_logs(tmp_path, simulated_logs) -> list[Path]:
    """Copies of two simulated logs (same mtimes), free to touch or replace."""
    d = tmp_path / "logs"
    d.mkdir()
    out = []
    for p in simulated_logs[:2]:
        out.append(Path(shutil.copy2(p, d / p.name)))
    return out


def _plans(jobs) -> list[dict]:
    return [json.loads(Path(j.output).read_text()) for j in jobs]


def test_made_from_digest_is_stable_and_changes_with_every_part(tmp_path, simulated_logs):
    log = Path(shutil.copy2(simulated_logs[0], tmp_path / "a.mcap"))
    cfg = load_config()
    base = dict(config=cfg, target="id:1", frame=None, detect=False, version="1.0.0")
    ref = made_from(log, **base)
    assert ref["digest"].startswith("sha256:") and len(ref["digest"]) == len("sha256:") + 64
    # same inputs, same digest; also after a JSON round trip (as read back from a plan)
    assert made_from(log, **base) == ref
    assert digest_of(json.loads(json.dumps(ref))) == ref["digest"]
    # only values count, not their source: defaults written in a file, or given on the command
    # line (``--mu 1``: an int where the default is the float 1.0)
    toml = tmp_path / "same.toml"
    toml.write_text("[place]\ndt_m = 0.15\n[pipeline]\nfuse = 5\n")
    assert cfg.get("place", "dt_m") == 0.15 and cfg.get("pipeline", "fuse") == 5
    assert made_from(log, **{**base, "config": load_config(toml)})["digest"] == ref["digest"]
    same_cli = cfg.with_overrides("place", dt_m=0.15).with_overrides("field", mu=1)
    assert cfg.get("field", "mu") == 1.0
    assert made_from(log, **{**base, "config": same_cli})["digest"] == ref["digest"]
    # a class label in another case picks the same object: the same plan
    cup = made_from(log, **{**base, "target": "cup"})
    assert made_from(log, **{**base, "target": " Cup"})["digest"] == cup["digest"]
    assert cup["parameters"]["target"] == "cup" and cup["digest"] != ref["digest"]

    variants = {
        "target": {**base, "target": "id:2"},
        "no target": {**base, "target": None},
        "frame": {**base, "frame": 0},
        "detect": {**base, "detect": True},
        "config value": {**base, "config": cfg.with_overrides("place", dt_m=0.2)},
        "config string": {**base, "config": cfg.with_overrides("fit", rect="min-area")},
        "version": {**base, "version": "1.0.1"},
    }
    digests = {name: made_from(log, **kw)["digest"] for name, kw in variants.items()}
    st = log.stat()
    os.utime(log, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # 1 ms later
    digests["mtime"] = made_from(log, **base)["digest"]
    with open(log, "ab") as f:
        f.write(b"\0")
    os.utime(log, ns=(st.st_atime_ns, st.st_mtime_ns))  # same mtime, one byte more
    digests["size"] = made_from(log, **base)["digest"]
    moved = log.rename(tmp_path / "b.mcap")
    digests["path"] = made_from(moved, **base)["digest"]
    assert ref["digest"] not in digests.values()
    assert len(set(digests.values())) == len(digests), digests
    # the record names the parts
    assert ref["input"]["path"] == str(log.resolve()) and ref["input"]["kind"] == "file"
    assert ref["input"]["files"] == [
        {"path": "a.mcap", "size_bytes": st.st_size, "mtime_ns": st.st_mtime_ns}
    ]
    assert ref["parameters"]["configuration"]["place"]["dt_m"] == 0.15
    assert ref["ecgrasp_version"] == "1.0.0"
    assert made_from(moved, config=cfg, target=None, frame=None, detect=None)[
        "ecgrasp_version"
    ] == (ecgrasp.__version__)


def test_what_changed_names_the_part_that_differs(tmp_path, simulated_logs):
    log = simulated_logs[0]
    cfg = load_config()
    base = dict(config=cfg, target="id:1", frame=None, detect=False, version="1.0.0")
    ref = made_from(log, **base)
    other = made_from(
        log, **{**base, "config": cfg.with_overrides("place", dt_m=0.2), "target": "id:2"}
    )
    assert what_changed(ref, other) == ("parameters changed (configuration.place.dt_m, target)")
    assert what_changed(ref, made_from(log, **{**base, "version": "1.1"})) == (
        "ecgrasp version changed (1.0.0 -> 1.1)"
    )
    assert what_changed(ref, made_from(simulated_logs[1], **base)) == "input changed"


def test_a_rosbag2_directory_is_identified_by_every_file_in_it(tmp_path):
    bag = tmp_path / "run1"
    (bag / "sub").mkdir(parents=True)
    (bag / "metadata.yaml").write_text("x")
    (bag / "run1_0.mcap").write_bytes(b"12345")
    (bag / "sub" / "extra.db3").write_bytes(b"1")
    ident = input_identity(bag)
    assert ident["kind"] == "directory" and ident["path"] == str(bag.resolve())
    assert [(f["path"], f["size_bytes"]) for f in ident["files"]] == [
        ("metadata.yaml", 1),
        ("run1_0.mcap", 5),
        ("sub/extra.db3", 1),
    ]
    cfg = load_config()
    before = made_from(bag, config=cfg, target=None, frame=None, detect=False)
    st = (bag / "sub" / "extra.db3").stat()
    os.utime(bag / "sub" / "extra.db3", ns=(st.st_atime_ns, st.st_mtime_ns + 1000))
    after = made_from(bag, config=cfg, target=None, frame=None, detect=False)
    assert after["digest"] != before["digest"]
    assert input_identity(tmp_path / "missing.mcap")["kind"] == "missing"


def test_second_batch_with_the_same_options_skips_every_log(tmp_path, two_logs):
    jobs = make_jobs(two_logs, tmp_path)
    first = run_batch(jobs, _settings())
    assert all(r["status"] in PLANNED for r in first), first
    assert all("replan_reason" not in r for r in first)
    plans = _plans(jobs)
    for rec, plan in zip(first, plans, strict=True):
        assert plan["made_from"]["digest"] == rec["digest"]
        assert plan["made_from"]["input"]["path"] == str(Path(rec["input"]).resolve())
    mtimes = [Path(j.output).stat().st_mtime_ns for j in jobs]
    second = run_batch(jobs, _settings())
    assert [r["status"] for r in second] == ["skipped", "skipped"]
    assert {r["reason"] for r in second} == {SAME_MADE_FROM}
    assert [r["digest"] for r in second] == [r["digest"] for r in first]
    assert [Path(j.output).stat().st_mtime_ns for j in jobs] == mtimes


@pytest.mark.parametrize(
    ("change", "because"),
    [
        ({"target": "id:2"}, "parameters changed (target)"),
        ({"config_path": "dt.toml"}, "parameters changed (configuration.place.dt_m)"),
        (
            {"overrides": {"pipeline": {"fuse": 1}, "place": {"clearance_m": 0.02}}},
            "parameters changed (configuration.place.clearance_m)",
        ),
        ({"detect": True}, "parameters changed (detect)"),
        ({"frame": 1}, "parameters changed (frame)"),
    ],
    ids=["target", "config-file", "override", "detect", "frame"],
)
def test_a_batch_with_another_option_plans_again(tmp_path, two_logs, change, because):
    (tmp_path / "dt.toml").write_text("[place]\ndt_m = 0.2\n")
    if "config_path" in change:
        change = {"config_path": str(tmp_path / change["config_path"])}
    jobs = make_jobs(two_logs[:1], tmp_path)
    (first,) = run_batch(jobs, _settings())
    assert first["status"] in PLANNED, first
    (again,) = run_batch(jobs, _settings(**change))
    assert again["status"] in PLANNED, again
    assert again["replan_reason"] == because
    assert again["digest"] != first["digest"]
    (plan,) = _plans(jobs)
    assert plan["made_from"]["digest"] == again["digest"]
    # the new plan is the one kept by the next run with the same options
    (third,) = run_batch(jobs, _settings(**change))
    assert third["status"] == "skipped" and third["digest"] == again["digest"]


def test_a_touched_or_replaced_input_is_planned_again(tmp_path, two_logs, simulated_logs):
    jobs = make_jobs(two_logs, tmp_path)
    first = run_batch(jobs, _settings())
    assert all(r["status"] in PLANNED for r in first), first
    st = two_logs[0].stat()
    os.utime(two_logs[0], ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    shutil.copyfile(simulated_logs[4], two_logs[1])  # another scene: other size
    again = run_batch(jobs, _settings())
    assert [r["status"] in PLANNED for r in again] == [True, True], again
    assert [r["replan_reason"] for r in again] == ["input changed", "input changed"]
    plan = _plans(jobs)[0]
    assert plan["made_from"]["input"]["files"][0]["mtime_ns"] == st.st_mtime_ns + 1_000_000_000


def test_a_plan_of_another_version_or_without_made_from_is_planned_again(
    tmp_path, two_logs, monkeypatch
):
    jobs = make_jobs(two_logs, tmp_path)
    with monkeypatch.context() as m:
        m.setattr(ecgrasp, "__version__", "0.0.9")
        first = run_batch(jobs, _settings())
    assert all(r["status"] in PLANNED for r in first), first
    assert {p["made_from"]["ecgrasp_version"] for p in _plans(jobs)} == {"0.0.9"}
    # an old plan without the record (keeps every other key)
    old = _plans(jobs)[1]
    del old["made_from"]
    Path(jobs[1].output).write_text(json.dumps(old))
    again = run_batch(jobs, _settings())
    assert [r["status"] in PLANNED for r in again] == [True, True], again
    assert again[0]["replan_reason"] == (
        f"ecgrasp version changed (0.0.9 -> {ecgrasp.__version__})"
    )
    assert again[1]["replan_reason"] == (
        "existing plan records no made_from (made by an older ecgrasp)"
    )
    assert {p["made_from"]["ecgrasp_version"] for p in _plans(jobs)} == {ecgrasp.__version__}
    # a truncated plan is not reused either
    Path(jobs[0].output).write_text('{"schema": "ecgrasp.plan/1", "sta')
    (rec, skipped) = run_batch(jobs, _settings())
    assert rec["status"] in PLANNED and rec["replan_reason"].startswith(
        "existing plan is unreadable or invalid"
    )
    assert skipped["status"] == "skipped"


def test_plans_of_single_place_and_of_an_artifact_record_made_from(tmp_path, two_logs):
    from typer.testing import CliRunner

    from ecgrasp_cli.app import app

    log = two_logs[0]
    stages = tmp_path / "stages"
    args = ["-t", "id:1", "--no-detect", "--fuse", "1", "--json"]
    r = CliRunner().invoke(app, ["place", str(log), *args, "--save-stages", str(stages)])
    assert r.exit_code in (0, 3), r.output
    assert json.loads(r.stdout)["made_from"]["parameters"]["detect"] is False
    single = Path(str(log.with_suffix("")) + ".plan.json")
    plan = json.loads(single.read_text())
    assert plan["made_from"]["input"]["path"] == str(log.resolve())
    # a batch over the log's directory, with the same options, keeps the plan `place LOG` made
    (rec,) = run_batch([BatchJob(str(log), str(single))], _settings())
    assert rec["status"] == "skipped" and rec["digest"] == plan["made_from"]["digest"]
    r = CliRunner().invoke(app, ["place", str(stages / "objects.mcap"), *args])
    assert r.exit_code in (0, 3), r.output
    art = json.loads(r.stdout)["made_from"]
    assert art["input"]["path"] == str((stages / "objects.mcap").resolve())
    assert art["parameters"]["detect"] is None and art["parameters"]["target"] == "id:1"
    assert art["digest"] == digest_of(art)
