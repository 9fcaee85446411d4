"""A quick seeded sample of ``bench/bench_fuzz.py``'s hostile inputs (issue 20): three of every
class, each read in this process as the fuzz worker reads it; each must give its class's one-line
error (or read, for negative stamps and images within the budget, one of which is planned), with
nothing printed by the libraries underneath."""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import numpy as np
import pytest

from ecgrasp.errors import EcgraspError
from ecgrasp.io.log_reader import open_log

_spec = importlib.util.spec_from_file_location(
    "bench_fuzz", Path(__file__).resolve().parents[2] / "bench" / "bench_fuzz.py"
)
bench_fuzz = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench_fuzz)


@pytest.mark.parametrize("kind", list(bench_fuzz.HOSTILE))
def test_hostile_class_gives_its_message(kind, tmp_path, capfd):
    g = np.random.default_rng(20)
    want = bench_fuzz.HOSTILE[kind]
    for k in range(3):
        case = tmp_path / f"c{k}"
        case.mkdir()
        path = bench_fuzz._hostile_case(kind, case, g)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a library warning is stray output too
            if want is None:
                with open_log(path) as log:
                    frames = list(log.frames())
                    assert len(frames) == 1
                    if kind == "negative_stamps" and path.suffix == ".mcap":
                        # (ROS 1 stamps are unsigned: none written)
                        assert any("are negative (before 1970)" in w for w in log.warnings)
                if kind == "at_budget":
                    # up to 13.4 Mpx, under the per-image budget: read, and planned (the fuzz
                    # bench's --place) into a valid plan
                    h, w = frames[0].depth_m.shape
                    assert frames[0].color_rgb.shape == (h, w, 3) and 0.3e6 <= h * w <= 13.5e6
                    if k == 0:
                        from ecgrasp.config import load_config

                        rec = bench_fuzz._place_case(str(path), load_config())
                        assert rec["place"] == "plan", rec
            else:
                with pytest.raises(EcgraspError) as err, open_log(path) as log:
                    list(log.frames())
                msg = str(err.value)
                assert want in msg and "\n" not in msg, msg
    out, errs = capfd.readouterr()
    assert out == "" and errs == ""
