"""Seeds from a frame's content: one frame, one stream; another frame or seed, another."""

import numpy as np

from ecgrasp.content_seed import content_hash, frame_rng


def _depth(rng: int = 0) -> np.ndarray:
    return np.random.default_rng(rng).uniform(0.5, 2.0, (24, 32)).astype(np.float32)


def test_the_same_content_gives_the_same_stream():
    a, b = _depth(), _depth().copy()
    assert content_hash(a) == content_hash(b)
    np.testing.assert_array_equal(frame_rng(3, a).random(8), frame_rng(3, b).random(8))


def test_one_changed_reading_or_another_seed_gives_another_stream():
    a = _depth()
    b = a.copy()
    b[5, 7] += 0.001
    assert content_hash(a) != content_hash(b)
    assert not np.array_equal(frame_rng(3, a).random(8), frame_rng(3, b).random(8))
    assert not np.array_equal(frame_rng(3, a).random(8), frame_rng(4, a).random(8))


def test_every_kind_of_missing_reading_hashes_alike():
    a = _depth()
    b, c = a.copy(), a.copy()
    a[2, 2], b[2, 2], c[2, 2] = np.nan, 0.0, -1.0
    assert content_hash(a) == content_hash(b) == content_hash(c)
    assert content_hash(a.astype(np.float64)) == content_hash(a)


def test_the_shape_is_part_of_the_hash():
    z = np.zeros((4, 6), np.float32)
    assert content_hash(z) != content_hash(z.reshape(6, 4))
    assert 0 <= content_hash(z) < 2**64
