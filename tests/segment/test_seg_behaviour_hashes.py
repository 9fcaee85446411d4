"""The default segment + fit gives exactly the recorded labels and footprints
(``behaviour_hashes.py``): speed-ups and refactors change no result unless a commit says so."""

import json

import pytest

from tests import shared_data
from tests.segment.behaviour_hashes import RECORD, real_cases, sim_cases

RECORDED = json.loads(RECORD.read_text())


def test_the_record_covers_every_frame():
    names = {n for n, _ in sim_cases()}
    assert names <= RECORDED.keys()
    assert sum(n.startswith("uois/") for n in RECORDED) == 18
    assert sum(n.startswith("6dof-graspnet/") for n in RECORDED) == 10
    assert sum(n.startswith("pcl-grabber/") for n in RECORDED) == 3
    assert sum(n.startswith("sim-colour/") for n in RECORDED) == 200


@pytest.mark.parametrize(
    "name,digest", list(sim_cases()), ids=lambda v: v if isinstance(v, str) else ""
)
def test_simulated_scene_unchanged(name, digest):
    assert digest() == RECORDED[name]


@pytest.mark.realdata
@pytest.mark.parametrize(
    "name,digest", list(real_cases()), ids=lambda v: v if isinstance(v, str) else ""
)
def test_real_frame_unchanged(name, digest):
    shared_data.require("realdata")
    assert digest() == RECORDED[name]
