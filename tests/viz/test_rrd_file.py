"""The rerun version in a .rrd header, and `ecgrasp view FILE.rrd` refusing another release's."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ecgrasp.errors import ArtifactError
from ecgrasp.viz.recording import open_recording
from ecgrasp.viz.rrd_file import (
    check_rrd_version,
    installed_rerun_version,
    rrd_writer_version,
    version_text,
)


def _write_rrd(path) -> None:
    import rerun as rr

    with open_recording(rrd_path=path) as rec:
        rec.log("world/p", rr.Points3D([[0.0, 0.0, 0.0]]))


def _with_version(src, dst, minor: int) -> None:
    data = bytearray(src.read_bytes())
    data[5] = minor  # header: magic (4 bytes), then major, minor, patch, flag
    dst.write_bytes(bytes(data))


def test_header_gives_the_installed_sdks_version(tmp_path):
    import rerun as rr

    path = tmp_path / "a.rrd"
    _write_rrd(path)
    assert rrd_writer_version(path) == installed_rerun_version()
    assert version_text(rrd_writer_version(path)) == rr.__version__.split("+")[0]
    assert check_rrd_version(path) == installed_rerun_version()


def test_another_release_line_is_refused_with_both_versions(tmp_path):
    good = tmp_path / "a.rrd"
    _write_rrd(good)
    old = tmp_path / "old.rrd"
    ours = installed_rerun_version()
    _with_version(good, old, ours[1] - 6)
    with pytest.raises(ArtifactError) as err:
        check_rrd_version(old)
    msg = str(err.value)
    assert f"written by rerun 0.{ours[1] - 6}.0" in msg and version_text(ours) in msg
    assert "pip install rerun-sdk==" in msg and "--rrd PATH" in msg


@pytest.mark.parametrize("data", [b"", b"RRF2", b"PK\x03\x04" + bytes(20)])
def test_not_a_recording(tmp_path, data):
    p = tmp_path / "x.rrd"
    p.write_bytes(data)
    with pytest.raises(ArtifactError, match="is not a Rerun recording"):
        rrd_writer_version(p)


def test_view_of_an_old_rrd_is_one_line_and_exit_1(tmp_path):
    good = tmp_path / "a.rrd"
    _write_rrd(good)
    old = tmp_path / "old.rrd"
    _with_version(good, old, installed_rerun_version()[1] - 1)
    r = subprocess.run(
        [sys.executable, "-m", "ecgrasp_cli.app", "view", str(old)], capture_output=True, text=True
    )
    assert r.returncode == 1
    assert r.stderr.count("\n") == 1 and "was written by rerun" in r.stderr
    assert "Traceback" not in r.stderr


def test_an_rrd_is_viewed_alone(tmp_path):
    good = tmp_path / "a.rrd"
    _write_rrd(good)
    r = subprocess.run(
        [sys.executable, "-m", "ecgrasp_cli.app", "view", str(good), str(tmp_path / "plan.json")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "a .rrd recording is opened alone" in r.stderr
