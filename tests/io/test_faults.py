"""Faults of the machine are not bugs (issue 20): a full or read-only disk is one line naming
the path; SIGTERM leaves no temporary file; a killed batch takes its workers with it; the
stage files of ``--save-stages`` and the plan are written all or nothing."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from ecgrasp.errors import ArtifactError
from ecgrasp.io import artifact as artifact_mod
from ecgrasp.io.artifact import Artifact, ArtifactFrame, write_artifacts
from ecgrasp.io.atomic import atomic_output, atomic_outputs


def _art(stage: str) -> Artifact:
    return Artifact(stage=stage, provenance={"stage": stage}, frames=[ArtifactFrame(0, 0)])


def test_a_full_disk_is_one_line_naming_the_output(tmp_path):
    target = tmp_path / "plan.json"
    with pytest.raises(ArtifactError) as err, atomic_output(target) as tmp:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    assert str(err.value) == f"cannot write {target}: No space left on device (ENOSPC)"
    assert list(tmp_path.iterdir()) == []  # no target, no .part


def test_a_read_only_directory_is_one_line(tmp_path, monkeypatch):
    import tempfile

    def refuse(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(tmp_path))

    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with (
        pytest.raises(ArtifactError, match=r"cannot write .*a\.mcap: Read-only file system"),
        atomic_outputs([tmp_path / "a.mcap"]),
    ):
        pass


def test_other_errors_pass_through_and_still_clean_up(tmp_path):
    with pytest.raises(ValueError), atomic_output(tmp_path / "x") as tmp:
        tmp.write_text("half")
        raise ValueError("a bug")
    assert list(tmp_path.iterdir()) == []


def test_several_artifacts_are_written_all_or_nothing(tmp_path, monkeypatch):
    real = artifact_mod._write_mcap
    calls = []

    def second_fails(tmp, art, display):
        calls.append(art.stage)
        if len(calls) == 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(tmp, art, display)

    monkeypatch.setattr(artifact_mod, "_write_mcap", second_fails)
    items = [(tmp_path / f"{s}.mcap", _art(s), ()) for s in ("segment", "detect", "fit")]
    with pytest.raises(ArtifactError, match=r"cannot write .*detect\.mcap: No space left"):
        write_artifacts(items)
    assert list(tmp_path.iterdir()) == []  # the first, written in full, is not left alone
    monkeypatch.setattr(artifact_mod, "_write_mcap", real)
    assert [p.name for p in write_artifacts(items)] == ["segment.mcap", "detect.mcap", "fit.mcap"]


def test_the_cli_reports_a_machine_fault_in_one_line(monkeypatch, capsys):
    import ecgrasp_cli.app

    def rofs():
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), "/mnt/ro/plan.json")

    monkeypatch.setattr(ecgrasp_cli.app, "app", rofs)
    with pytest.raises(SystemExit) as ex:
        ecgrasp_cli.app.main()
    assert ex.value.code == 1
    assert capsys.readouterr().err == "error: cannot use /mnt/ro/plan.json: Read-only file system\n"
    assert signal.getsignal(signal.SIGTERM) is ecgrasp_cli.app._on_sigterm
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def test_sigterm_removes_the_temporary_file(tmp_path):
    script = textwrap.dedent(
        f"""
        import os, signal, time
        from pathlib import Path
        import ecgrasp_cli.app
        from ecgrasp.io.atomic import atomic_output
        signal.signal(signal.SIGTERM, ecgrasp_cli.app._on_sigterm)
        with atomic_output(Path({str(tmp_path / "plan.json")!r})) as tmp:
            tmp.write_text("half a plan")
            Path({str(tmp_path / "ready")!r}).write_text("")
            time.sleep(60)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script], stderr=subprocess.PIPE, text=True, cwd=Path.cwd()
    )
    deadline = time.monotonic() + 60
    while not (tmp_path / "ready").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert any(p.suffix == ".part" for p in tmp_path.iterdir())
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143
    assert err == "terminated (SIGTERM): no partial output left\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ready"]


def _dead(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_worker_dies_with_its_killed_parent(tmp_path):
    (tmp_path / "parent.py").write_text(
        textwrap.dedent(
            """
            import multiprocessing as mp, os, sys, time
            from pathlib import Path
            from ecgrasp.batch import _worker_init

            def child(ready, parent):
                _worker_init(parent)
                Path(ready).write_text(str(os.getpid()))
                time.sleep(120)

            if __name__ == "__main__":
                ctx = mp.get_context("spawn")
                ctx.Process(target=child, args=(sys.argv[1], os.getpid())).start()
                time.sleep(120)
            """
        )
    )
    ready = tmp_path / "ready"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path.cwd()), str(tmp_path)])}
    parent = subprocess.Popen([sys.executable, str(tmp_path / "parent.py"), str(ready)], env=env)
    deadline = time.monotonic() + 60
    while not (ready.exists() and ready.read_text()) and time.monotonic() < deadline:
        time.sleep(0.05)
    child = int(ready.read_text())
    parent.kill()  # kill -9: no handler runs in the parent
    parent.wait(timeout=30)
    deadline = time.monotonic() + 20
    while not _dead(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    alive = not _dead(child)
    if alive:
        os.kill(child, signal.SIGKILL)
    assert not alive


SAMPLE = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"


def test_save_stages_and_the_plan_land_together_or_not_at_all(tmp_path, monkeypatch):
    from ecgrasp.config import load_config
    from ecgrasp.stages.pipeline import run_pipeline

    stages, plan = tmp_path / "st", tmp_path / "plan.json"
    real = Path.write_text

    def full_at_the_plan(self, *a, **k):  # the disk fills up at the last file, the plan
        if self.name.startswith(".plan.json."):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, *a, **k)

    monkeypatch.setattr(Path, "write_text", full_at_the_plan)
    cfg = load_config().with_overrides("place", interference="dt")  # a plan with a field
    run = dict(config=cfg, detect=False, save_stages=stages, plan_output=plan)
    with pytest.raises(ArtifactError, match=r"cannot write .*plan\.json: No space left"):
        run_pipeline(SAMPLE, **run)
    assert list(stages.iterdir()) == [] and not plan.exists()  # no stage without its plan
    monkeypatch.setattr(Path, "write_text", real)
    res = run_pipeline(SAMPLE, **run)
    assert (
        sorted(p.name for p in stages.iterdir())
        == [
            "detections.mcap",
            "field.mcap",
            "objects.mcap",
            "segment.mcap",
        ][1:]
    )  # (no detector: no detections artifact)
    import json

    assert json.loads(plan.read_text())["target_id"] == res.plan["target_id"]


def test_without_a_plan_the_stage_files_are_still_written(tmp_path):
    import rgbd_logs as logs

    from ecgrasp.config import load_config
    from ecgrasp.errors import EcgraspError
    from ecgrasp.stages.pipeline import run_pipeline

    log = tmp_path / "tiny.mcap"
    logs.write_rgbd_log(log, n_frames=1)  # random depth: no table, so no plan
    stages, plan = tmp_path / "st", tmp_path / "plan.json"
    with pytest.raises(EcgraspError, match=r"perception failed|no target given"):
        run_pipeline(log, config=load_config(), detect=False, save_stages=stages, plan_output=plan)
    assert sorted(p.name for p in stages.iterdir()) == ["objects.mcap", "segment.mcap"]
    assert not plan.exists()


def test_an_interrupt_while_a_decoder_is_made_leaves_stdout_and_stderr_in_place():
    # (a batch turns SIGTERM into KeyboardInterrupt; with contextlib.redirect_stderr an
    # interrupt inside its __enter__ left sys.stderr swapped, and the batch's last line unseen)
    import sys

    from ecgrasp.io.mcap_source import _silently

    out, err = sys.stdout, sys.stderr

    def interrupted(*args):
        print("rosidl says", file=sys.stderr)
        raise KeyboardInterrupt("signal 15")

    with pytest.raises(KeyboardInterrupt):
        _silently(interrupted, "cdr", None)
    assert sys.stdout is out and sys.stderr is err
    assert _silently(lambda a: a * 2, 21) == 42 and sys.stderr is err
