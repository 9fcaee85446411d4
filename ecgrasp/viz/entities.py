"""The entity tree of an ecgrasp recording: every path the ``log_*`` modules write to.

One place for the layout, so the blueprint, the tests and ``docs/viz.md`` agree. The 3-D world
is the table frame when a stage artifact gives ``T_table_from_camera`` (Z up, the table plane at
z = 0), else the robot base frame when the log has extrinsics, else the camera optical frame.

=================================  =========================================================
path                               what
=================================  =========================================================
``world``                          view coordinates (Z up) and the per-frame object classes
``world/base``                     the robot base frame (axes), when known
``world/camera``                   camera pose (``Transform3D``) and ``Pinhole``
``world/camera/color``             colour ``Image``
``world/camera/depth``             ``DepthImage`` (metres), back-projects in the 3-D view
``world/camera/detections``        detector ``Boxes2D`` (COCO class ids)
``world/camera/segmentation``      instance labels ``SegmentationImage`` (value = object id)
``world/camera/naming/named``      segment: detections that name an object (``Boxes2D``)
``world/camera/naming/dropped``    segment: dropped detections, grey, their reason as label
``world/table/plane``              the table plane (a flat mesh over the workspace)
``world/table/workspace``          the workspace outline (line strip): its polygon (by default
                                   the board shrunk by the clearance), else its rectangle
``world/objects/points``           every object's points, class id = object id
``world/objects/boxes``            oriented 3-D boxes (``Boxes3D`` with quaternions)
``world/objects/envelopes``        envelope rectangles Rs on the table (line strips)
``world/objects/ellipses``         circumscribed ellipses El on the table (line strips)
``world/fields/<stage>/<field>``   a field as a heatmap lying in the table plane
``world/fields/<stage>/minimum``   the field's minimum (one point)
``fields/<stage>/<field>``         the same field as a 2-D colour-mapped image (top view)
``fields/<stage>/<field>/minimum`` the minimum in image pixels
``world/plan/moves``               one arrow per move, pick → place
``world/plan/placed``              each moved footprint (ellipse + rectangle) at its new pose
``world/plan/grasp``               the target grasp: centre point and jaw line
``world/plan/grasp/fingers``       the target grasp's hand: finger 1, finger 2, palm (boxes)
``world/plan/moves/pick_fingers``  each move's hand where it picks the object (boxes)
``plan/summary``                   ``TextDocument`` with the plan in words
``summary/<stage>``                ``TextDocument`` per artifact (provenance, per-frame status)
=================================  =========================================================

``<stage>`` is ``stage_<k>`` (k = 1, 2, ... the plan stage) and ``<field>`` is ``resultant``,
``attractive_<id>`` or ``repulsive_<id>``.
"""

from __future__ import annotations

WORLD = "world"
BASE = "world/base"
CAMERA = "world/camera"
COLOR = "world/camera/color"
DEPTH = "world/camera/depth"
DETECTIONS = "world/camera/detections"
SEGMENTATION = "world/camera/segmentation"
NAMING_NAMED = "world/camera/naming/named"
NAMING_DROPPED = "world/camera/naming/dropped"
TABLE_PLANE = "world/table/plane"
WORKSPACE = "world/table/workspace"
OBJECT_POINTS = "world/objects/points"
OBJECT_BOXES = "world/objects/boxes"
OBJECT_ENVELOPES = "world/objects/envelopes"
OBJECT_ELLIPSES = "world/objects/ellipses"
PLAN_MOVES = "world/plan/moves"
PLAN_PLACED = "world/plan/placed"
PLAN_GRASP = "world/plan/grasp"
PLAN_GRASP_FINGERS = "world/plan/grasp/fingers"
PLAN_PICK_FINGERS = "world/plan/moves/pick_fingers"
PLAN_SUMMARY = "plan/summary"

FRAME_TIMELINE = "frame"
CAPTURE_TIMELINE = "capture_time"


def field_stage_name(stage: int) -> str:
    """``stage_<k>`` for plan stage ``k`` (1-based)."""
    return f"stage_{int(stage)}"


def field_3d(stage: int, field: str) -> str:
    """Path of a field's heatmap in the 3-D world."""
    return f"world/fields/{field_stage_name(stage)}/{field}"


def field_2d(stage: int, field: str) -> str:
    """Path of a field's 2-D colour-mapped image."""
    return f"fields/{field_stage_name(stage)}/{field}"


def summary(stage: str) -> str:
    """Path of an artifact's text summary."""
    return f"summary/{stage}"
