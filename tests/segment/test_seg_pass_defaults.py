"""A pass's Params holds every threshold of its algorithm, and the ones the configuration does
not set default to the algorithm's own keyword defaults (one value in two places: this test
keeps them together)."""

import dataclasses
import inspect

import pytest

from ecgrasp.segment.coloured import coloured_objects
from ecgrasp.segment.dark import dark_objects
from ecgrasp.segment.flat import flat_objects
from ecgrasp.segment.occlusion import merge_occluded
from ecgrasp.segment.passes import find_coloured, find_dark, find_flat
from ecgrasp.segment.passes import find_sparse as find_sparse_pass
from ecgrasp.segment.passes import merge_occluded as merge_occluded_pass
from ecgrasp.segment.passes import merge_rims as merge_rims_pass
from ecgrasp.segment.passes import split_stacked as split_stacked_pass
from ecgrasp.segment.passes import split_touching as split_touching_pass
from ecgrasp.segment.stacked import split_stacked
from ecgrasp.segment.touching import split_touching

# keywords that are the frame's, not thresholds (the box gives them; the flat finder's
# ``clusters`` are the objects found so far)
FRAME = {"fx", "fy", "cx", "cy", "T_camera_from_table", "origin_px", "runs", "rgb"}
FRAME |= {"height_min_m", "workspace_m", "xy_m", "polygon_m", "clusters"}


@pytest.mark.parametrize(
    "params, algorithm",
    [
        (split_touching_pass.Params, split_touching),
        (split_stacked_pass.Params, split_stacked),
        (merge_occluded_pass.Params, merge_occluded),
        (find_flat.Params, flat_objects),
        (find_dark.Params, dark_objects),
        (find_coloured.Params, coloured_objects),
        (merge_rims_pass.Params, merge_rims_pass.merge_rims),
        (find_sparse_pass.Params, find_sparse_pass.sparse_clusters),
    ],
)
def test_params_hold_the_algorithms_thresholds_with_its_defaults(params, algorithm):
    keywords = {
        name: p.default
        for name, p in inspect.signature(algorithm).parameters.items()
        if p.kind is inspect.Parameter.KEYWORD_ONLY and name not in FRAME
    }
    fields = {f.name: f.default for f in dataclasses.fields(params)}
    assert set(fields) == set(keywords)
    for name, default in fields.items():
        if default is dataclasses.MISSING:  # set from the configuration: required in both
            assert keywords[name] is inspect.Parameter.empty, name
        else:
            assert default == keywords[name], name
