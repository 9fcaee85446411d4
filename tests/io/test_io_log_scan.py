"""The header-only scan helpers: stamps from serialised bytes, one-to-one stamp pairing."""

from __future__ import annotations

import struct

import numpy as np

from ecgrasp.io.log_scan import pair_by_stamp, stamp_from_header

MS = 1_000_000


def test_stamp_from_cdr_and_ros1_bytes():
    le = b"\x00\x01\x00\x00" + struct.pack("<iI", 1_700_000_000, 250) + b"rest"
    be = b"\x00\x00\x00\x00" + struct.pack(">iI", 1_700_000_000, 250) + b"rest"
    ros1 = struct.pack("<III", 7, 1_700_000_000, 250) + b"rest"
    want = 1_700_000_000 * 1_000_000_000 + 250
    assert stamp_from_header(le, cdr=True) == want
    assert stamp_from_header(be, cdr=True) == want
    assert stamp_from_header(ros1, cdr=False) == want
    assert stamp_from_header(b"short", cdr=True) == 0


def test_pairs_are_one_to_one_nearest_within_tolerance():
    color = [0, 33 * MS, 66 * MS, 100 * MS]
    depth = [2 * MS, 31 * MS, 35 * MS, 99 * MS, 500 * MS]  # 31 and 35 compete for colour 33
    pairs = pair_by_stamp(color, depth, tolerance_ns=20 * MS)
    # 31 and 35 are both 2 ms from 33: the tie goes to the earlier depth image; 66 and 500
    # have no partner within 20 ms.
    assert pairs == [(0, 0), (1, 1), (3, 3)]
    used_c = [i for i, _ in pairs]
    used_d = [j for _, j in pairs]
    assert len(set(used_c)) == len(used_c) and len(set(used_d)) == len(used_d)
    assert all(abs(color[i] - depth[j]) <= 20 * MS for i, j in pairs)


def test_pairing_random_jitter_recovers_the_true_pairs():
    g = np.random.default_rng(5)
    t = np.cumsum(g.uniform(30, 36, size=200)) * MS
    color = [int(x) for x in t]
    depth = [int(x + g.uniform(-8, 8) * MS) for x in t]
    perm = g.permutation(200)  # out-of-order colour messages
    color_shuffled = [color[k] for k in perm]
    pairs = pair_by_stamp(color_shuffled, depth, tolerance_ns=20 * MS)
    assert len(pairs) == 200
    assert all(perm[i] == j for i, j in pairs)
    assert [j for _, j in pairs] == list(range(200))  # sorted by depth stamp
