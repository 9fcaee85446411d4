"""Round trips of the artifact container in both formats, atomic writes, and its errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ecgrasp.errors import ArtifactError
from ecgrasp.io.artifact import (
    Artifact,
    ArtifactFrame,
    DisplayMessage,
    artifact_stage,
    read_artifact,
    write_artifact,
)


def _artifact(rng: np.random.Generator) -> Artifact:
    frames = []
    for k, n in enumerate([3, 0, 2]):
        frames.append(
            ArtifactFrame(
                index=10 + k,
                log_time_ns=1_700_000_000_123_456_789 + k,
                meta={"status": "ok" if n else "failed", "reason": None if n else "no plane"},
                tables={
                    "objects": {
                        "id": np.arange(1, n + 1, dtype=np.int32),
                        "label": np.array(["cup", "unknown", "apple"][:n], dtype=str),
                        "center_table_m": rng.normal(size=(n, 3)),
                        "corners_table_m": rng.normal(size=(n, 4, 2)),
                    }
                },
                arrays={
                    "labels": rng.integers(0, 4, size=(5, 7), dtype=np.int32),
                    "points": rng.normal(size=(11, 3)).astype(np.float32),
                },
            )
        )
    return Artifact(stage="segment", provenance={"stage": "segment", "x": [1, 2]}, frames=frames)


@pytest.mark.parametrize("suffix", [".mcap", ".npz"])
def test_round_trip_preserves_every_value(tmp_path, suffix):
    art = _artifact(np.random.default_rng(0))
    path = write_artifact(tmp_path / f"a{suffix}", art)
    back = read_artifact(path, expect_stage="segment")
    assert back.stage == "segment"
    assert back.provenance == art.provenance
    assert [f.index for f in back.frames] == [10, 11, 12]
    for a, b in zip(art.frames, back.frames, strict=True):
        assert a.log_time_ns == b.log_time_ns
        assert a.meta == b.meta
        for col, v in a.tables["objects"].items():
            got = b.tables["objects"][col]
            assert got.shape == v.shape
            assert got.dtype.kind == v.dtype.kind
            np.testing.assert_array_equal(got, v)
        for name, v in a.arrays.items():
            assert b.arrays[name].dtype == v.dtype
            np.testing.assert_array_equal(b.arrays[name], v)
    assert artifact_stage(path) == "segment"


def test_npz_is_flat_one_row_per_object_and_needs_no_pickle(tmp_path):
    path = write_artifact(tmp_path / "a.npz", _artifact(np.random.default_rng(1)))
    with np.load(path, allow_pickle=False) as z:
        assert z["objects/id"].tolist() == [1, 2, 3, 1, 2]
        assert z["objects/frame_row"].tolist() == [0, 0, 0, 2, 2]
        header = json.loads(str(z["__ecgrasp__"]))
        assert header["stage"] == "segment"
        assert z["frames/1/labels"].shape == (5, 7)


def test_mcap_display_channel_is_written_and_ignored_on_read(tmp_path):
    from mcap.reader import make_reader

    msg = DisplayMessage(
        topic="/ecgrasp/detect/annotations",
        schema_name="foxglove.ImageAnnotations",
        schema={"type": "object"},
        log_time_ns=5,
        payload={"points": []},
    )
    path = write_artifact(tmp_path / "a.mcap", _artifact(np.random.default_rng(2)), display=[msg])
    with open(path, "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert topics == {"/ecgrasp/segment", "/ecgrasp/detect/annotations"}
    assert len(read_artifact(path).frames) == 3


def test_refuses_to_overwrite_without_flag(tmp_path):
    art = _artifact(np.random.default_rng(3))
    write_artifact(tmp_path / "a.mcap", art)
    with pytest.raises(ArtifactError, match="already exists; pass --overwrite"):
        write_artifact(tmp_path / "a.mcap", art)
    write_artifact(tmp_path / "a.mcap", art, overwrite=True)


def test_failed_write_leaves_no_file(tmp_path):
    art = _artifact(np.random.default_rng(4))
    art.frames[0].arrays["bad"] = np.array([object()], dtype=object)
    with pytest.raises(ArtifactError, match="object arrays"):
        write_artifact(tmp_path / "a.mcap", art)
    assert list(tmp_path.iterdir()) == []


def test_missing_output_directory(tmp_path):
    with pytest.raises(ArtifactError, match="does not exist; create it first"):
        write_artifact(tmp_path / "nope" / "a.npz", _artifact(np.random.default_rng(5)))


def test_wrong_stage_is_named(tmp_path):
    path = write_artifact(tmp_path / "a.npz", _artifact(np.random.default_rng(6)))
    with pytest.raises(ArtifactError, match="is a 'segment' artifact but a 'fit-ellipses'"):
        read_artifact(path, expect_stage="fit-ellipses")


def test_not_an_artifact(tmp_path):
    p = tmp_path / "x.npz"
    np.savez(p, a=np.zeros(3))
    with pytest.raises(ArtifactError, match="not an ecgrasp artifact"):
        read_artifact(p)
    assert artifact_stage(p) is None
    q = tmp_path / "garbage.mcap"
    q.write_bytes(b"\x00" * 100)
    with pytest.raises(ArtifactError, match="cannot read MCAP artifact"):
        read_artifact(q)
    with pytest.raises(ArtifactError, match="does not exist"):
        read_artifact(tmp_path / "missing.mcap")
