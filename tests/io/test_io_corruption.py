"""Seeded corruption of small logs: the reader either reads or raises an EcgraspError, silently.

Byte flips, cuts and overwritten runs hit schemas, headers, chunk records and pixels; whatever
they hit, the user must get a one-line error (or frames and warnings), never a traceback and
never stray prints from the libraries underneath.
"""

from __future__ import annotations

import numpy as np
import pytest
import rgbd_logs as logs

from ecgrasp.errors import EcgraspError
from ecgrasp.io.log_reader import open_log


def _corrupt(data: bytes, g: np.random.Generator, mode: int) -> bytes:
    b = bytearray(data)
    if mode == 0:
        for _ in range(int(g.integers(1, 8))):
            b[int(g.integers(0, len(b)))] = int(g.integers(0, 256))
    elif mode == 1:
        b = b[: int(g.integers(0, len(b)))]
    else:
        at = int(g.integers(0, len(b) - 8))
        b[at : at + 8] = g.bytes(8)
    return bytes(b)


@pytest.mark.parametrize("fmt", ["mcap", "ros1"])
def test_corrupted_logs_fail_cleanly(tmp_path, capfd, fmt):
    src = tmp_path / ("src.mcap" if fmt == "mcap" else "src.bag")
    kw = {"chunk_size": 2000, "compression": "none"} if fmt == "mcap" else {"compression": "none"}
    tf = [("base_link", "camera_color_optical_frame", np.eye(4))]
    logs.write_rgbd_log(src, fmt=fmt, n_frames=3, tf=tf, **kw)
    data = src.read_bytes()
    g = np.random.default_rng(11)
    outcomes = {"read": 0, "error": 0}
    for trial in range(90):
        p = tmp_path / f"t{trial}{src.suffix}"
        p.write_bytes(_corrupt(data, g, trial % 3))
        try:
            with open_log(p) as log:
                frames = list(log.frames())
            assert all(f.color_rgb.shape == (24, 32, 3) for f in frames)
            outcomes["read"] += 1
        except EcgraspError as e:
            assert "\n" not in str(e)
            outcomes["error"] += 1
        p.unlink()
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert outcomes["read"] > 0 and outcomes["error"] > 0, outcomes
