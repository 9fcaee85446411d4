"""The default viewer layout: the 3-D scene, the camera image and the resultant field side by side.

Left (wide): the 3-D world (table frame) with the camera frustum, the back-projected depth, the
object points, boxes, envelopes and ellipses, the resultant field heatmap of the first plan stage
and the plan arrows. Right, stacked: the camera image with detections and segmentation, the
resultant field of the first plan stage as a top-view image, and the plan summary text.
The time panel opens on the ``frame`` timeline.
"""

from __future__ import annotations

from typing import Any

from ecgrasp.viz import entities as ent


def default_blueprint(*, stage: int = 1) -> Any:
    """The :class:`rerun.blueprint.Blueprint` every ecgrasp recording opens with.

    Parameters
    ----------
    stage : int
        The plan stage whose resultant field is shown (1 = the first interference object).
    """
    import rerun.blueprint as rrb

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
    )
    view_image = rrb.Spatial2DView(name="camera", origin=ent.CAMERA)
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
