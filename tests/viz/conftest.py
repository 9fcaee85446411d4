"""Fixtures of the viz tests: Rerun in strict mode, a recording to a temporary .rrd."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
import rerun as rr  # a dependency of ecgrasp: missing, these tests must fail, not skip


@pytest.fixture(autouse=True)
def _strict_rerun():
    """Logging mistakes raise instead of being logged as warnings by the SDK."""
    old = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(old)


@pytest.fixture
def recorded(tmp_path: Path) -> Callable:
    """``recorded(fn)``: run ``fn(rec)`` on a recording saved to a .rrd, return it read back."""
    from viz_rrd import Recording

    from ecgrasp.viz.recording import open_recording

    counter = iter(range(1000))

    def run(fn: Callable) -> Recording:
        path = tmp_path / f"rec{next(counter)}.rrd"
        with open_recording(rrd_path=path, recording_id="test") as rec:
            fn(rec)
        return Recording(path)

    return run
