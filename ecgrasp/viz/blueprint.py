"""The default viewer layout: the 3-D scene, the camera image and the resultant field side by side.

Left (wide): the 3-D world (table frame) with the camera frustum, the back-projected depth, the
object points, boxes, envelopes and ellipses, the resultant field heatmap of the first plan stage
and the plan arrows. Right, stacked: the camera image with detections and segmentation, the
resultant field of the first plan stage as a top-view image, and the plan summary text.
The time panel opens on the ``frame`` timeline.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ecgrasp.viz import entities as ent


def default_blueprint(
    *,
    stage: int = 1,
    eye_position_m: Sequence[float] | None = None,
    look_target_m: Sequence[float] | None = None,
) -> Any:
    """The :class:`rerun.blueprint.Blueprint` every ecgrasp recording opens with.

    Parameters
    ----------
    stage : int
        The plan stage whose resultant field is shown (1 = the first interference object).
    eye_position_m, look_target_m : (3,) float, optional
        Where the 3-D view's eye starts and what it looks at, world frame, metres (see
        :func:`eye_behind_camera`); default the viewer's own choice.
    """
    import rerun.blueprint as rrb

    eye = None
    if eye_position_m is not None and look_target_m is not None:
        eye = rrb.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=[float(v) for v in eye_position_m],
            look_target=[float(v) for v in look_target_m],
            eye_up=[0.0, 0.0, 1.0],
        )

    resultant_3d = ent.field_3d(stage, "resultant")
    view_3d = rrb.Spatial3DView(
        name="3-D scene (table frame)",
        origin=ent.WORLD,
        # Every field of every stage lies in the same plane: show only the chosen resultant.
        contents=[
            "+ $origin/**",
            "- world/fields/**",
            f"+ {resultant_3d}/**",
        ],
        eye_controls=eye,
    )
    # The depth image would cover the colour one in 2-D; it shows as a point cloud in 3-D.
    view_image = rrb.Spatial2DView(
        name="camera", origin=ent.CAMERA, contents=["+ $origin/**", f"- {ent.DEPTH}"]
    )
    view_field = rrb.Spatial2DView(
        name=f"resultant field, stage {stage}", origin=ent.field_2d(stage, "resultant")
    )
    view_text = rrb.Tabs(
        rrb.TextDocumentView(name="plan", origin=ent.PLAN_SUMMARY),
        rrb.TextDocumentView(name="stages", origin="summary"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            view_3d,
            rrb.Vertical(view_image, view_field, view_text, row_shares=[3, 3, 2]),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=ent.FRAME_TIMELINE),
        collapse_panels=False,
    )


def eye_behind_camera(
    T_world_from_camera: np.ndarray,
    target_m: Sequence[float],
    *,
    back_off: float = 0.35,
    turn_rad: float = 0.5,
    rise_m: float = 0.2,
) -> tuple[np.ndarray, np.ndarray]:
    """A 3-D eye behind, beside and above the camera, looking at ``target_m`` (Z-up world).

    Returns ``(eye_position_m, look_target_m)``, (3,) each. The eye starts on the line from the
    target through the camera, ``back_off`` times the camera's distance further out, is turned
    ``turn_rad`` about the vertical through the target (so the camera frustum does not block the
    view and heights show) and raised by ``rise_m``.
    """
    cam = np.asarray(T_world_from_camera, dtype=np.float64)[:3, 3]
    target = np.asarray(target_m, dtype=np.float64).reshape(3)
    d = (1.0 + back_off) * (cam - target)
    c, s = np.cos(turn_rad), np.sin(turn_rad)
    d = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2] + rise_m])
    return target + d, target
