"""`ecgrasp view --serve-web`: a headless web viewer that gets the recording, until stopped."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
import viz_scene as sc

from ecgrasp.errors import EcgraspError
from ecgrasp.io.artifact import write_artifact
from ecgrasp.viz.recording import ViewerError
from ecgrasp.viz.web_viewer import WebViewer, port_is_free

ECGRASP = str(Path(sys.executable).parent / "ecgrasp")


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, *, timeout_s: float = 30.0) -> int:
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with urllib.request.urlopen(url, timeout=2) as r:
                return r.status
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_web_viewer_serves_and_stops_with_its_child():
    web, grpc = _free_port(), _free_port()
    with WebViewer(web_port=web, grpc_port=grpc) as viewer:
        assert viewer.grpc_url == f"rerun+http://127.0.0.1:{grpc}/relay"
        assert viewer.url.startswith(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp")
        assert _wait_http(f"http://127.0.0.1:{web}/") == 200
    # the real viewer (a child of rerun's Python wrapper) is gone too: both ports are free
    assert port_is_free(web) and port_is_free(grpc)


def test_a_port_in_use_is_refused_naming_the_option():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        busy = s.getsockname()[1]
        with (
            pytest.raises(ViewerError, match=rf"port {busy} is in use.*--web-port"),
            WebViewer(web_port=busy, grpc_port=_free_port()),
        ):
            pass
    assert issubclass(ViewerError, EcgraspError)


def test_a_missing_recording_says_why_the_viewer_did_not_start(tmp_path):
    with (
        pytest.raises(ViewerError, match=r"did not start: .*does not exist"),
        WebViewer(web_port=_free_port(), grpc_port=_free_port(), rrd_path=tmp_path / "nope.rrd"),
    ):
        pass


def test_view_serve_web_without_a_display_until_ctrl_c(tmp_path):
    obj = write_artifact(tmp_path / "obj.npz", sc.objects_artifact())
    web, grpc = _free_port(), _free_port()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    cmd = [ECGRASP, "view", str(obj), "--serve-web", "--web-port", str(web)]
    err_path = tmp_path / "stderr.txt"
    with err_path.open("w") as err_file:
        proc = subprocess.Popen(
            [*cmd, "--grpc-port", str(grpc)],
            stdout=subprocess.PIPE,
            stderr=err_file,
            text=True,
            env=env,
        )
        try:
            # the address is printed once the recording has gone to the relay
            deadline = time.monotonic() + 60
            while "Ctrl-C stops it" not in err_path.read_text():
                assert proc.poll() is None and time.monotonic() < deadline, err_path.read_text()
                time.sleep(0.1)
            assert _wait_http(f"http://127.0.0.1:{web}/") == 200
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    err = err_path.read_text()
    assert proc.returncode == 0, err
    assert "the web viewer:" in out and "object(s)" in out
    assert f"open http://127.0.0.1:{web}/?url=rerun%2Bhttp" in err
    assert port_is_free(web) and port_is_free(grpc)


def test_serve_web_with_rerun_url_is_a_usage_error(tmp_path):
    obj = write_artifact(tmp_path / "obj.npz", sc.objects_artifact())
    r = subprocess.run(
        [ECGRASP, "view", str(obj), "--serve-web", "--rerun-url", "rerun+http://h:1/relay"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "--serve-web is a viewer of its own" in r.stderr


def test_view_without_a_display_fails_in_one_line(tmp_path):
    obj = write_artifact(tmp_path / "obj.npz", sc.objects_artifact())
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    r = subprocess.run([ECGRASP, "view", str(obj)], capture_output=True, text=True, env=env)
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1, r.stderr
    assert "no display" in r.stderr
    assert all(o in r.stderr for o in ("--rrd", "--rerun-url", "--serve-web"))


def test_a_stage_with_rerun_and_no_display_stops_before_the_work(tmp_path):
    out = tmp_path / "plan.json"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    sample = Path(__file__).resolve().parents[2] / "sample_data" / "experiment3.mcap"
    r = subprocess.run(
        [ECGRASP, "place", str(sample), "-o", str(out), "--no-detect", "--rerun"],
        capture_output=True,
        text=True,
        env=env,
    )
    assert r.returncode == 1 and "no display" in r.stderr and "--serve-web" in r.stderr
    assert not out.exists()  # refused before planning: nothing written
