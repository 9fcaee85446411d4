"""SIGTERM to the whole process group of a batch (what ``timeout``, systemd and Slurm send):
no traceback from the workers, only complete plans, and a re-run finishes the rest."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def test_process_group_sigterm_stops_workers_quietly(tmp_path, simulated_logs):
    data = tmp_path / "logs"
    data.mkdir()
    n = 16
    for k in range(n):  # the five logs, copied several times (a batch drops duplicate paths)
        shutil.copy(simulated_logs[k % len(simulated_logs)], data / f"log_{k:02d}.mcap")
    out = tmp_path / "plans"
    cmd = [ECGRASP, "place", str(data), "-o", str(out), "-t", "id:1", "--no-detect"]
    cmd += ["--fuse", "1", "--jobs", "2"]
    p = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and p.poll() is None:
        if out.is_dir() and any(out.glob("*.plan.json")):
            break
        time.sleep(0.02)
    assert p.poll() is None, "the batch ended before it could be interrupted"
    os.killpg(p.pid, signal.SIGTERM)  # the parent and both workers at once
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130
    assert "Traceback" not in err, err
    assert "interrupted: the plans written so far are complete; re-run to finish" in err
    done = sorted(x.name for x in out.iterdir())
    assert all(name.endswith(".plan.json") for name in done), done  # no temporary files
    assert 0 < len(done) < n
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert "Traceback" not in r.stderr
    assert len(list(out.glob("*.plan.json"))) == n, r.stderr
    assert f"{len(done)} skipped" in r.stderr.splitlines()[-1]
