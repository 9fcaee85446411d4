"""A rendered D435 scene (``bench_perceived_plans``'s: 8 objects, gaps 1-3 cm, the near
stand-off) segmented and fitted with the defaults, as the behaviour record runs them."""

from ecgrasp.simulate import random_layout
from ecgrasp.simulate.render import render_frame, stream_intrinsics
from tests.segment.behaviour_hashes import run_segment_fit


def rendered_d435(seed: int):
    """(scene, frame, segment result, objects table) of D435 ``near`` scene ``seed``."""
    scene = random_layout(
        8,
        rng=seed,
        gap_range_m=(0.01, 0.03),
        camera_intrinsics=stream_intrinsics("d435"),
        camera_standoff="near",
    )
    frame = render_frame(scene, rng=seed, resolution="d435")
    res, tab = run_segment_fit(
        frame.depth_m,
        frame.intrinsics,
        rgb=frame.color_rgb,
        T_base_from_camera=frame.T_base_from_camera,
        rng=seed,
    )
    return scene, frame, res, tab
