"""Stage ``field``: an objects artifact → the field artifact (stage ``field``), one record per
plan stage: every object's field and the resultant on the workspace grid, the valid-centre mask,
the grid geometry and the minimum (docs/artifacts.md, "Field").
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

import ecgrasp
from ecgrasp.field.potential import Grid, field_on_grid
from ecgrasp.io.artifact import Artifact, ArtifactFrame, write_artifact
from ecgrasp.io.atomic import check_output_path
from ecgrasp.place.constraints import feasible_mask
from ecgrasp.place.planner import PlannerParams, StageRecord
from ecgrasp.stages.place import plan_frame

STAGE = "field"


def stage_frame(
    rec: StageRecord, grid: Grid, *, index: int, log_time_ns: int, target_id: int
) -> ArtifactFrame:
    """The field-artifact record of one plan stage."""
    arrays: dict[str, np.ndarray] = {"x_m": grid.xs, "y_m": grid.ys}
    resultant = np.zeros((grid.ny, grid.nx), np.float32)
    for f in rec.fields:
        g = field_on_grid(f, grid)
        arrays[f"field_{f.object_id}"] = g
        resultant += g
    arrays["resultant"] = resultant
    valid = feasible_mask(
        grid.xs,
        grid.ys,
        semi_axes_m=rec.semi_axes_m,
        yaw_rad=rec.yaw_rad,
        others=rec.other_ellipses,
        constraints=rec.constraints,
    )
    arrays["valid"] = valid.astype(np.uint8)
    p = rec.proposal
    minimum = None
    if p is not None:
        minimum = {"center_table_m": list(p.center_m), "yaw_rad": p.yaw_rad, "value": p.field_value}
    fields = rec.fields
    table = {
        "object_id": np.array([f.object_id for f in fields], np.int32),
        "kind": np.array([f.kind for f in fields], dtype=str),
        "coefficient": np.array([f.coefficient for f in fields]),
        "kappa": np.array([f.kappa for f in fields]),
        "ellipse_center_m": np.array([f.ellipse.center_m for f in fields]).reshape(-1, 2),
        "ellipse_semi_axes_m": np.array([f.ellipse.semi_axes_m for f in fields]).reshape(-1, 2),
        "ellipse_yaw_rad": np.array([f.ellipse.yaw_rad for f in fields]),
    }
    meta = {
        "plan_stage": rec.step,
        "grasped_id": rec.grasped_id,
        "target_id": target_id,
        "grid": grid.to_dict(),
        "minimum": minimum,
        "placement_yaw_rad": rec.yaw_rad,
        "constraints": {
            "workspace_table_m": list(rec.constraints.workspace_table_m),
            "workspace_polygon_table_m": (
                None
                if rec.constraints.workspace_polygon_table_m is None
                else [list(v) for v in rec.constraints.workspace_polygon_table_m]
            ),
            "target_center_m": list(rec.constraints.target_center_m),
            "dt_m": rec.constraints.dt_m,
            "clearance_m": rec.constraints.clearance_m,
            # the gripper's ways the placement keeps clear of (--interference gripper)
            "keep_out": [
                {
                    "center_m": [float(v) for v in e.center_m],
                    "semi_axes_m": [float(e.a), float(e.b)],
                    "yaw_rad": float(e.yaw_rad),
                    "name": name,
                }
                for e, name in zip(
                    rec.constraints.keep_out, rec.constraints.keep_out_names, strict=False
                )
            ],
        },
    }
    return ArtifactFrame(index, log_time_ns, meta=meta, tables={"fields": table}, arrays=arrays)


def run_field(
    objects_path: str | os.PathLike,
    output: str | os.PathLike,
    *,
    target: str,
    params: PlannerParams,
    frame_index: int | None = None,
    workspace_table_m: Sequence[float] | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Plan one frame with our fields and write every stage's fields as an artifact.

    Returns a summary: output, status, reason, per-stage grasped id, minimum, timings (ms).
    """
    check_output_path(output, overwrite=overwrite)
    t0 = time.perf_counter()
    result, fr = plan_frame(
        objects_path,
        target=target,
        params=params,
        frame_index=frame_index,
        workspace_table_m=workspace_table_m,
    )
    plan = result.plan
    ws = plan["parameters"]["workspace_table_m"]
    grid = Grid.over(ws, params.resolution_m)
    frames = []
    per_stage = []
    for rec in result.stages:
        t1 = time.perf_counter()
        frames.append(
            stage_frame(
                rec,
                grid,
                index=fr.index,
                log_time_ns=fr.log_time_ns,
                target_id=int(plan["target_id"]),
            )
        )
        frames[-1].meta["timings_ms"] = {
            "placement": plan["timings_ms"].get(f"stage_{rec.step}", float("nan")),
            "grids": (time.perf_counter() - t1) * 1e3,
        }
        per_stage.append(
            {
                "plan_stage": rec.step,
                "grasped_id": rec.grasped_id,
                "minimum": frames[-1].meta["minimum"],
                "timings_ms": frames[-1].meta["timings_ms"],
            }
        )
    if not frames:
        # Nothing to move (or no target): one record saying so, without grids.
        frames.append(
            ArtifactFrame(
                fr.index,
                fr.log_time_ns,
                meta={
                    "plan_stage": 0,
                    "status": plan["status"],
                    "reason": plan["reason"],
                    "grid": grid.to_dict(),
                    "minimum": None,
                    "target_id": plan["target_id"],
                },
            )
        )
    for f in frames:
        f.meta["plan_status"] = plan["status"]
        f.meta["plan_reason"] = plan["reason"]
    src = Path(objects_path)
    provenance = {
        "tool": "ecgrasp",
        "version": ecgrasp.__version__,
        "stage": STAGE,
        "parameters": dict(plan["parameters"]),
        "input": {"path": str(src), "size_bytes": src.stat().st_size},
        "source_frames": [int(fr.log_time_ns)],
    }
    write_artifact(output, Artifact(STAGE, provenance, frames), overwrite=overwrite)
    return {
        "output": str(output),
        "status": plan["status"],
        "reason": plan["reason"],
        "target_id": plan["target_id"],
        "frame_index": int(fr.index),
        "grid": grid.to_dict(),
        "stages": per_stage,
        "timings_ms": {"total": (time.perf_counter() - t0) * 1e3, **plan["timings_ms"]},
    }
