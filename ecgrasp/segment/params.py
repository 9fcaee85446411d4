"""The options of one frame's segmentation (the configuration's ``[segment]`` section): one
home for every default; ``ecgrasp config`` gives each one line of meaning
(``ecgrasp/config_meaning.py``) and ``docs/perception.md`` the measurements behind them."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class SegmentParams:
    """Options of :func:`segment_frame` (metres, points).

    ``workspace_m`` is ``[xmin, ymin, xmax, ymax]`` in the base frame when the frame has
    extrinsics, else in the table frame; ``None`` = the board shrunk by
    ``board_clearance_m``, a polygon (the pass-through then tests the table's hull).
    """

    height_min_m: float = 0.005
    height_max_m: float = 0.40
    workspace_m: tuple[float, float, float, float] | None = None
    cluster_tolerance_m: float = 0.008
    # the link tolerance follows the point spacing z/f: clip(3 z/f, 4 mm, cluster_tolerance_m)
    cluster_spacing_factor: float = 3.0
    cluster_tolerance_min_m: float = 0.004
    min_cluster_points: int = 40
    # ... and at least this much seen area, sum of (z/fx)(z/fy) over its pixels (2 cm^2; 40
    # points are 4 cm^2 for a Kinect v2 SD at 1 m but 0.7 cm^2 for a VGA camera at 0.8 m)
    min_cluster_area_m2: float = 2e-4
    max_cluster_points: int | None = None
    plane_threshold_m: float = 0.01
    ransac_hypotheses: int = 256
    # the height threshold is raised to noise_sigmas x the plane's RMS residual on noisy
    # tables, so that the table's own noise does not stick to the objects' feet
    noise_sigmas: float = 2.5
    # a clustered object must have >= 10 % of its points this high (noise blobs on the table
    # are a few millimetres high; a pen lying flat is ~12 mm)
    min_object_height_m: float = 0.01
    # clusters whose footprints overlap by this share of the smaller one are one object (the
    # outside and the inside of a bowl); 0 disables the merge
    merge_overlap: float = 0.25
    # clusters whose highest points lie on one circle are the two halves of a hollow object
    # (bowl, mug) cut apart by a rim without depth readings; False disables the merge
    merge_rims: bool = True
    # second pass for sparse, noisy objects (dark objects under a ToF camera): leftover points
    # binned on this grid in the table plane; 0 disables it
    sparse_cell_m: float = 0.01
    # drop mixed pixels between the two sides of a depth edge (they bridge 1 cm gaps); off:
    # it also removes steep faces and split 26 of 380 simulated objects (merges 4 -> 0)
    drop_flying_pixels: bool = False
    # instead, a cluster holding mixed pixels is cut where dropping them leaves parts whose
    # footprints stand at least this far apart (two objects); 0 disables it
    split_bridged_gap_m: float = 0.006
    # a cluster showing at most this area (m^2, 25 cm^2) joins the larger cluster of the same
    # height (tops within 5 mm) whose footprint comes within 11 mm (a flat top or a grazing
    # face broken off by noise), where the point spacing z/f is at least
    # merge_fragments_spacing_share (0.9) of the clustering's finest link, cluster_tolerance_m
    # / cluster_spacing_factor (there the tolerance cap binds; merge_fragments_spacing_m); 0
    # disables it
    merge_fragments_area_m2: float = 2.5e-3
    merge_fragments_spacing_share: float = 0.9
    # ... and wherever the points are, such a fragment whose footprint comes within this far
    # (m; the far rim of a tray cut off by a row of mixed pixels, 5 mm away); 0 disables it
    merge_fragments_near_gap_m: float = 0.006
    # clusters of the same height (tops within 5 mm) are the parts of one object (split by a
    # nearer occluder, or a top broken by noise) when the hull of their joint footprint, at
    # the top height, is hidden or surface wherever the camera has a reading: at most this
    # share of it seen through (the gap between two neighbours is); 0 disables it
    merge_occluded_max_seen: float = 0.1
    # with a registered colour image (``rgb``): a cluster is cut along concave creases into
    # parts of different colours of at least this seen area (touching or stacked objects,
    # see ecgrasp/segment/touching.py); 0 disables it
    split_touching_area_m2: float = 1e-3
    # with the colour image: objects standing on a horizontal face at least this large (seen
    # area) of another object's cluster are split off (see ecgrasp/segment/stacked.py); 0
    # disables it
    split_stacked_face_m2: float = 2e-4
    # with a registered colour image: thin objects lying flat (a marker reads 2-6 mm high, under
    # the height threshold) are found where a group of free pixels near the table differs
    # from the table in colour and stands above the table around it (ecgrasp/segment/flat.py),
    # showing at least this seen area (m^2); 0 disables it
    flat_min_area_m2: float = 5e-4
    # ... and a flat part of a clustered object lying at least this far (m) outside the
    # footprint of its part above 1.5 cm (a marker touching a box) is cut off as an object of
    # its own (1-2.5 ms more per uois frame); 0 disables it
    flat_peel_m: float = 0.015
    # a clustered object seen over less than this area (m^2, 10 cm^2) must rise to
    # small_low_top_m (the 97.5th percentile of its heights): smaller, lower clusters are
    # the table's noise blobs (a dark table under a ToF camera) and mixed pixels at the
    # objects' feet; 0 disables it
    small_low_area_m2: float = 1e-3
    small_low_top_m: float = 0.025
    # ... and with a registered colour image, one that is a smear of mixed pixels behind an
    # object's edge (a quarter or more of it seen edge-on, reaching the table, of the
    # colour of the table around it or of an object it borders: ecgrasp/segment/smear.py)
    # is dropped; False keeps it
    drop_smears: bool = True
    # with a registered colour image, a cluster of any size that stays under small_low_top_m
    # at the border of the table's extent, of the table's colour around it, is the table's
    # own far edge rising off the fitted plane (ecgrasp/segment/table_edge.py) and is
    # dropped; False keeps it
    drop_table_edges: bool = True
    # with a registered colour image: a cluster's outline pixels that read its depth but show
    # the background's colour, beside a farther or missing reading, are a stereo camera's
    # fattened edge and are freed, the last step of the clustering (ecgrasp/segment/
    # fattening.py); False keeps them
    trim_fattened: bool = True
    # with a registered colour image: a region darker than this share of the table's
    # luminance that holds readings well above the table no object took is a dark object
    # (a black object under a time-of-flight camera returns few readings; ecgrasp/segment/
    # dark.py); 0 disables it
    dark_max_luma_ratio: float = 0.4
    # with a registered colour image: a free region of a hue that neither the table nor any
    # object next to it has (by at least this many degrees) that holds readings well above
    # the table no object took is an object, and its parts on both sides of a nearer object
    # are one (a small object seen past an occluder; ecgrasp/segment/coloured.py); 0
    # disables it
    coloured_min_hue_deg: float = 60.0
    # detections name the objects found (ecgrasp/segment/naming.py): a box names the object
    # whose image bounding box it overlaps by this IoU, of which this share of the pixels
    # lies inside the box (grown by 10 %)
    name_min_iou: float = 0.5
    name_min_inside: float = 0.8
    # the support surface ("board", ecgrasp/segment/board.py) and the rule that an object
    # stands on it (ecgrasp/segment/standing.py), on the connected clusters before any split:
    # a cluster whose lowest points (2nd percentile) are more than board_max_foot_m above the
    # table, its foot neither hidden by anything nearer nor resting on another cluster, is
    # hanging (an arm, a gripper); one reaching the plane with a lower surface next to its
    # foot (a depth jump), or its foot more than board_beyond_m outside the board, stands
    # beyond its edge; a low one (top under board_rim_top_m) lying along the board's
    # boundary is its rim. False keeps them all (the board still gives the workspace)
    board_reject: bool = True
    board_max_foot_m: float = 0.04
    board_beyond_m: float = 0.03
    board_rim_top_m: float = 0.03
    # the default workspace (no ``workspace_m``): the board's outline shrunk by this much (the
    # placement's default clearance; plus half a cell, board.workspace_polygon_of), so no
    # placement leaves it
    board_clearance_m: float = 0.01
    # the image size (pixels) the thresholds were set at (640 x 480): a frame of 2.8x it or
    # more (1280x720 and up) is segmented on bins of the largest whole factor whose bins
    # still number 0.7x it (binning.py); 0: never binned
    work_pixels: int = 307_200
    # every pass's own thresholds that the configuration sets (``[segment.<pass>]`` tables,
    # ecgrasp/segment/pass_knobs.py): (pass name, key, value); the others keep their
    # defaults, the fields of each pass's ``Params``
    tuning: tuple[tuple[str, str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.tuning:  # (the passes are read only when a threshold is set)
            from ecgrasp.segment.pass_knobs import check_tuning

            check_tuning(tuple(self.tuning))

    @property
    def merge_fragments_spacing_m(self) -> float:
        """The closest point spacing ``merge_fragments`` counts as one surface:
        ``merge_fragments_spacing_share`` of the clustering's finest link
        (``cluster_tolerance_m / cluster_spacing_factor``: where the tolerance cap binds),
        metres. (Derived here only: the pass's ``min_spacing_m`` is this.)"""
        return (
            self.merge_fragments_spacing_share
            * self.cluster_tolerance_m
            / self.cluster_spacing_factor
        )
