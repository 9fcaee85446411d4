"""One line of meaning for every configuration setting (what ``ecgrasp config`` prints beside
its value and source): here for the sections' settings, in each pass's ``Params.meanings`` for
the segmentation passes' own thresholds (``[segment.<pass>]``, :func:`meaning_of` reads both).
``tests/test_config.py`` checks that every setting has one and that none is left over; the
reasons and the measurements behind the defaults are in ``docs/``."""

from __future__ import annotations

MEANING: dict[tuple[str, str], str] = {
    # [reader]
    ("reader", "color_topic"): "colour image topic (None: found by the sensor's usual names)",
    ("reader", "depth_topic"): "depth image topic (None: found by the sensor's usual names)",
    ("reader", "info_topic"): "camera_info topic (None: the colour or depth stream's)",
    ("reader", "extrinsics"): "a YAML/JSON file of T_base_from_camera (None: the log's "
    "/tf_static, else the table frame alone)",
    ("reader", "max_image_pixels"): "per-image budget, pixels: a log with a larger image is "
    "refused from its headers, before decoding",
    # [detect]
    ("detect", "score"): "smallest detection score kept (0-1)",
    ("detect", "classes"): "comma-separated classes kept (None: all)",
    ("detect", "exclude"): "comma-separated classes dropped (boxes that cover the whole table)",
    ("detect", "roi"): "where the detector looks: 'table' (the table's crop), 'full' or 'tiles'",
    ("detect", "backend"): "inference backend: 'onnxruntime' (default, no torch), 'opencv' or "
    "'torch'",
    ("detect", "weights"): "another SSD state dict or ONNX model (None: the shipped one)",
    # [segment]
    ("segment", "height_min_m"): "pass-through: lowest height above the table kept, m",
    ("segment", "height_max_m"): "pass-through: highest height above the table kept, m",
    ("segment", "workspace_m"): "pass-through rectangle [x0, y0, x1, y1], m, base frame (table "
    "frame without extrinsics); None: the board shrunk by board_clearance_m",
    ("segment", "cluster_tolerance_m"): "clustering: largest link between neighbouring readings, m",
    ("segment", "cluster_spacing_factor"): "clustering: the link follows the point spacing "
    "z/f times this (clipped to the tolerances)",
    ("segment", "cluster_tolerance_min_m"): "clustering: smallest link tolerance, m",
    ("segment", "min_cluster_points"): "size filter: fewest readings of an object",
    ("segment", "work_pixels"): (
        "image size the thresholds were set at, pixels: a frame of 2.8x it or more is "
        "segmented on whole-factor bins nearest it (0: never)"
    ),
    ("segment", "min_cluster_area_m2"): "size filter: least seen area of an object, m^2",
    ("segment", "max_cluster_points"): "size filter: most readings of an object (None: no limit)",
    ("segment", "plane_threshold_m"): "table plane: inlier distance of the RANSAC fit, m",
    ("segment", "ransac_hypotheses"): "table plane: RANSAC hypotheses per round",
    ("segment", "noise_sigmas"): "the height threshold rises to this many times the plane's "
    "RMS residual on noisy tables",
    ("segment", "min_object_height_m"): "an object has 10 % of its readings at least this high, m",
    ("segment", "merge_overlap"): "pass merge_overlapping: share of the smaller footprint the "
    "other covers (0: off)",
    ("segment", "merge_rims"): "pass merge_rims: join the two halves of a hollow object on "
    "one round rim",
    ("segment", "sparse_cell_m"): "pass find_sparse: grid cell for sparse, noisy objects, m "
    "(0: off)",
    ("segment", "drop_flying_pixels"): "drop the mixed pixels at depth edges before "
    "clustering (off: split_bridged cuts at them instead)",
    ("segment", "split_bridged_gap_m"): "pass split_bridged: gap two parts joined only by "
    "mixed pixels keep, m (0: off)",
    ("segment", "merge_fragments_area_m2"): "pass merge_fragments: largest fragment that "
    "rejoins a cluster of its height, m^2 (0: off)",
    ("segment", "merge_fragments_spacing_share"): "pass merge_fragments: only where the point "
    "spacing z/f reaches this share of the finest link (tolerance / spacing factor)",
    ("segment", "merge_fragments_near_gap_m"): "after the size filter: a small cluster this "
    "near a larger one of its height joins it, m (0: off)",
    ("segment", "merge_occluded_max_seen"): "pass merge_occluded: share of the gap between two "
    "parts seen through that still joins them (0: off)",
    ("segment", "split_touching_area_m2"): "pass split_touching (colour): smallest part of "
    "another colour a crease cut leaves, m^2 (0: off)",
    ("segment", "split_stacked_face_m2"): "pass split_stacked (colour): smallest top face an "
    "object standing on it is cut off, m^2 (0: off)",
    ("segment", "flat_min_area_m2"): "pass find_flat (colour): smallest flat object lying on "
    "the table, m^2 (0: off)",
    ("segment", "flat_peel_m"): "pass find_flat: a flat part this far outside a cluster's "
    "footprint is its own object, m (0: off)",
    ("segment", "small_low_area_m2"): "a cluster seen over less than this must rise to "
    "small_low_top_m, m^2 (0: off)",
    ("segment", "small_low_top_m"): "the height such a small cluster's top must reach, m",
    ("segment", "drop_smears"): "drop small smears of mixed pixels behind objects' edges (colour)",
    ("segment", "drop_table_edges"): "drop the table's own far edge rising off the plane (colour)",
    ("segment", "trim_fattened"): (
        "free a stereo camera's fattened edges: outline pixels of the background's colour (colour)"
    ),
    ("segment", "dark_max_luma_ratio"): "pass find_dark (colour): darker than this share of "
    "the table's luminance (0: off)",
    ("segment", "coloured_min_hue_deg"): "pass find_coloured (colour): hue difference from "
    "the table and its neighbours, degrees (0: off)",
    ("segment", "name_min_iou"): "a detection names the object whose image box it overlaps "
    "by this IoU",
    ("segment", "name_min_inside"): "... and of which this share of the pixels lies inside the box",
    ("segment", "board_reject"): "drop what does not stand on the board (hanging, beyond its "
    "edge, its rim)",
    ("segment", "board_max_foot_m"): "a cluster whose lowest points are higher than this "
    "above the table hangs, m",
    ("segment", "board_beyond_m"): "a cluster whose foot lies farther than this outside the "
    "board stands beyond its edge, m",
    ("segment", "board_rim_top_m"): "a low cluster (top under this) along the board's "
    "boundary is its rim, m",
    ("segment", "board_clearance_m"): "the default workspace is the board shrunk by this, m",
    # [fit]
    ("fit", "rect"): "footprint rectangle: 'pca' (the paper's, along the major axis) or 'min-area'",
    # [field]
    ("field", "mu"): "weight of the attractive field (μ)",
    ("field", "k_rep"): "weight of the repulsive fields",
    ("field", "kappa"): "reach of a repulsive field (κ): it halves at ρ² = 1 + κ²",
    ("field", "h_ref_m"): "an object this tall repels with strength k_rep, m",
    ("field", "d_cg_min_m"): "floor on the centre distance d_cg of touching objects, m",
    # [gripper]
    ("gripper", "max_opening_m"): "widest opening of the jaws, m",
    ("gripper", "finger_width_m"): "each finger's extent across the jaw axis, m",
    ("gripper", "finger_thickness_m"): "each finger's extent along the jaw axis, outside the "
    "opening, m",
    ("gripper", "finger_length_m"): "fingers' length below the palm (how deep they go), m",
    ("gripper", "opening_margin_m"): "free gap kept between each finger and the object, m",
    ("gripper", "yaw_step_deg"): "grasp yaws tried: the object's axis and every this many "
    "degrees (≤ 15)",
    ("gripper", "approach"): "'top-down' (the only approach modelled)",
    # [place]
    ("place", "method"): "placement method: 'ellipse' (ours), 'rect-apf', 'rsc' or 'circle'",
    ("place", "interference"): "what is in the way: 'gripper' (the fingers' boxes) or 'dt' "
    "(the paper's centre distance)",
    ("place", "dt_m"): "Dt: the paper's interference distance, and a placement's least "
    "distance from the target, m",
    ("place", "clearance_m"): "least gap between a placed footprint and every other, m",
    ("place", "resolution_m"): "grid step of the placement search (refined below it), m",
    ("place", "place_yaw"): "'keep' (a moved object keeps its yaw) or 'free' (15° steps)",
    ("place", "rsc_samples"): "placements the rsc baseline samples",
    # [pipeline]
    ("pipeline", "target"): "the target: a class label, id:N or pixel:U,V (None: the log's own)",
    ("pipeline", "fuse"): "frames of one scene fused before segmenting",
    ("pipeline", "seed"): "seed of the random steps (mixed with each frame's content)",
    ("pipeline", "memory_budget_gb"): "memory a batch's workers may take in all, GB (None: 80 "
    "% of the machine's)",
}


def meaning_of(section: str, key: str) -> str:
    """The one line of meaning of the setting ``section.key``."""
    if section.startswith("segment."):
        from ecgrasp.segment.pass_knobs import knobs

        table = section.removeprefix("segment.")
        return next(k.meaning for k in knobs() if k.table == table and k.key == key)
    return MEANING[(section, key)]
