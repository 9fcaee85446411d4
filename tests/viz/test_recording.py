"""Opening recordings: sinks, atomic .rrd files, the blueprint, the timelines, errors."""

from __future__ import annotations

import pytest
from viz_rrd import Recording

from ecgrasp.errors import ArtifactError, ConfigError
from ecgrasp.viz import entities as ent
from ecgrasp.viz.recording import (
    ViewerError,
    check_display,
    check_viewer_url,
    display_missing,
    open_recording,
    set_frame_time,
    viewer_url,
)


def _log_point(rec, k: int) -> None:
    import rerun as rr

    set_frame_time(rec, index=k, log_time_ns=1_000_000_000 * (k + 1) + 5)
    rec.log("world/p", rr.Points3D([[k, 0.0, 0.0]]))


def test_rrd_has_both_timelines_and_the_blueprint(tmp_path):
    path = tmp_path / "a.rrd"
    with open_recording(rrd_path=path, recording_id="r1") as rec:
        for k in range(3):
            _log_point(rec, k)
    r = Recording(path)
    assert [s.recording_id for s in r.recordings] == ["r1"]
    assert len(r.blueprints) == 1
    rows = r.rows["world/p"]
    assert [row.times["frame"] for row in rows] == [0, 1, 2]
    # capture_time is the log's own clock in ns; no wall-clock log_time timeline
    stamps = [row.times["capture_time"] for row in rows]
    assert stamps == [1_000_000_005, 2_000_000_005, 3_000_000_005]
    assert all(set(row.times) == {"frame", "capture_time"} for row in rows)
    assert r.at_frame("world/p", "Points3D:positions", 2) == [[2.0, 0.0, 0.0]]


def test_no_sink_is_a_config_error():
    with pytest.raises(ConfigError, match="nothing to send the recording to"), open_recording():
        pass


def test_rrd_name_must_end_in_rrd(tmp_path):
    with (
        pytest.raises(ConfigError, match=r"must end in \.rrd"),
        open_recording(rrd_path=tmp_path / "a.mcap"),
    ):
        pass


def test_existing_rrd_needs_overwrite(tmp_path):
    path = tmp_path / "a.rrd"
    path.write_bytes(b"old")
    with (
        pytest.raises(ArtifactError, match="already exists; pass --overwrite"),
        open_recording(rrd_path=path),
    ):
        pass
    assert path.read_bytes() == b"old"
    with open_recording(rrd_path=path, overwrite=True) as rec:
        _log_point(rec, 0)
    assert "world/p" in Recording(path).entities


def test_rrd_in_missing_folder_is_refused(tmp_path):
    with (
        pytest.raises(ArtifactError, match="does not exist; create it first"),
        open_recording(rrd_path=tmp_path / "nope" / "a.rrd"),
    ):
        pass


def test_failed_run_leaves_no_file(tmp_path):
    path = tmp_path / "a.rrd"
    with pytest.raises(RuntimeError, match="boom"), open_recording(rrd_path=path) as rec:
        _log_point(rec, 0)
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_bad_viewer_url_is_a_config_error():
    with pytest.raises(ConfigError, match="is not a Rerun viewer url"):
        check_viewer_url("http://localhost:9876")
    with pytest.raises(ConfigError, match=r"expected e.g. rerun\+http://127\.0\.0\.1:9876/relay"):
        check_viewer_url("rerun+http://localhost:9876/grpc")
    # rerun 0.47 serves /relay and still accepts the /proxy of earlier releases
    assert check_viewer_url("rerun+http://127.0.0.1:9876/relay").endswith("/relay")
    assert check_viewer_url("rerun+http://127.0.0.1:9876/proxy").endswith("/proxy")
    assert viewer_url(9877) == "rerun+http://127.0.0.1:9877/relay"


def test_display_is_required_only_to_spawn_a_window(monkeypatch):
    import sys

    monkeypatch.setattr(sys, "platform", "linux")
    assert display_missing({}) == "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    assert display_missing({"DISPLAY": ":0"}) is None
    assert display_missing({"WAYLAND_DISPLAY": "wayland-0"}) is None
    with pytest.raises(ViewerError) as err:
        check_display({})
    assert all(opt in str(err.value) for opt in ("--rrd", "--rerun-url", "--serve-web"))
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_SOCKET", raising=False)
    with (
        pytest.raises(ViewerError, match="cannot open a Rerun viewer: no display"),
        open_recording(spawn=True),
    ):
        pass


def test_streams_to_a_viewer_url_and_a_file_at_once(tmp_path):
    """A gRPC sink (a server hosted by the test) and the file sink get the data together."""
    import socket

    import rerun as rr

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server_rec = rr.RecordingStream("ecgrasp-test-server")
    url = server_rec.serve_relay(grpc_port=port)
    assert url == viewer_url(port)
    path = tmp_path / "b.rrd"
    with open_recording(rrd_path=path, url=url) as rec:
        _log_point(rec, 0)
    server_rec.disconnect()
    assert Recording(path).at_frame("world/p", "Points3D:positions", 0) == [[0.0, 0.0, 0.0]]


def test_entity_paths_are_under_world_or_panels():
    paths = [v for k, v in vars(ent).items() if k.isupper() and isinstance(v, str) and "/" in v]
    assert all(p.startswith(("world/", "plan/")) for p in paths)
    assert ent.field_3d(2, "resultant") == "world/fields/stage_2/resultant"
    assert ent.field_2d(1, "repulsive_3") == "fields/stage_1/repulsive_3"
