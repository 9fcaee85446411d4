"""Stage ``place``: an objects artifact (``fit-ellipses``) → the plan JSON ``ecgrasp.plan/1``.

Thin glue: pick a frame of the objects artifact, hand its objects table to
:func:`ecgrasp.place.planner.run_planner`, write the plan atomically.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ecgrasp.errors import ArtifactError, ConfigError
from ecgrasp.io.artifact import Artifact, ArtifactFrame, read_artifact
from ecgrasp.io.atomic import atomic_output, check_output_path
from ecgrasp.place.plan import validate_plan
from ecgrasp.place.planner import PlannerParams, PlanResult, run_planner

OBJECTS_STAGE = "fit-ellipses"


def select_frame(art: Artifact, path: Path, frame_index: int | None) -> ArtifactFrame:
    """The frame with log index ``frame_index``, or the first frame whose status is ok."""
    if not art.frames:
        raise ArtifactError(f"objects artifact {path} has no frames")
    if frame_index is not None:
        for fr in art.frames:
            if fr.index == frame_index:
                break
        else:
            have = ", ".join(str(f.index) for f in art.frames[:20])
            raise ConfigError(f"{path} has no frame {frame_index} (frames: {have})")
        if fr.meta.get("status", "ok") != "ok":
            raise ArtifactError(
                f"frame {frame_index} of {path} has status {fr.meta.get('status')!r} "
                f"({fr.meta.get('reason')}); pick another one with --frame"
            )
        return fr
    for fr in art.frames:
        if fr.meta.get("status", "ok") == "ok":
            return fr
    first = art.frames[0]
    raise ArtifactError(
        f"no frame of {path} has status ok (frame {first.index}: {first.meta.get('reason')}); "
        "re-run the perception stages"
    )


def _matrix(v: Any, name: str, path: Path) -> np.ndarray | None:
    if v is None:
        return None
    try:
        T = np.asarray(v, dtype=np.float64).reshape(4, 4)
    except (TypeError, ValueError) as err:
        raise ArtifactError(f"{path}: frame meta {name} is not a 4x4 matrix") from err
    return T


def plan_frame(
    objects_path: str | os.PathLike,
    *,
    target: str,
    params: PlannerParams,
    frame_index: int | None = None,
    workspace_table_m: Sequence[float] | None = None,
    rng: int | None = None,
) -> tuple[PlanResult, ArtifactFrame]:
    """Run the planner on one frame of an objects artifact; returns the result and the frame."""
    path = Path(objects_path)
    art = read_artifact(path, expect_stage=OBJECTS_STAGE)
    fr = select_frame(art, path, frame_index)
    result = plan_record(
        fr,
        path=path,
        default_log=str(art.provenance.get("input", {}).get("path", path)),
        target=target,
        params=params,
        workspace_table_m=workspace_table_m,
        rng=rng,
    )
    result.plan["input"] = {"path": str(path), "size_bytes": path.stat().st_size}
    return result, fr


def plan_record(
    fr: ArtifactFrame,
    *,
    path: Path,
    default_log: str,
    target: str,
    params: PlannerParams,
    workspace_table_m: Sequence[float] | None = None,
    rng: int | None = None,
) -> PlanResult:
    """Run the planner on one objects-artifact record (``path`` names it in error messages)."""
    meta = fr.meta
    ws = workspace_table_m if workspace_table_m is not None else meta.get("workspace_table_m")
    # the recorded default workspace is the board's polygon (its bounding box in ws); an
    # explicit rectangle replaces both
    poly = None if workspace_table_m is not None else meta.get("workspace_polygon_table_m")
    if ws is None:
        raise ArtifactError(f"{path} records no workspace_table_m; pass --workspace X0,Y0,X1,Y1")
    objects = fr.tables.get("objects")
    if objects is None:
        raise ArtifactError(f"frame {fr.index} of {path} has no 'objects' table")
    source = {
        "log": str(meta.get("source_log") or default_log),
        "frame_index": int(fr.index),
        "log_time_ns": int(fr.log_time_ns),
    }
    try:
        result = run_planner(
            objects,
            target=target,
            workspace_table_m=ws,
            workspace_polygon_table_m=poly,
            params=params,
            labels_image=fr.arrays.get("labels"),
            T_base_from_table=_matrix(meta.get("T_base_from_table"), "T_base_from_table", path),
            T_table_from_camera=_matrix(
                meta.get("T_table_from_camera"), "T_table_from_camera", path
            ),
            source=source,
            rng=rng,
        )
    except ValueError as err:
        if str(err).startswith(("target", "workspace")):
            raise ConfigError(str(err)) from err
        raise ArtifactError(f"{path} frame {fr.index}: {err}") from err
    return result


def plan_text(plan: dict[str, Any]) -> str:
    """The plan file's text: the plan validated against ``ecgrasp.plan/1``, as indented JSON."""
    validate_plan(plan)
    return json.dumps(plan, indent=2, allow_nan=False) + "\n"


def write_plan(path: str | os.PathLike, plan: dict[str, Any], *, overwrite: bool) -> Path:
    """Write the plan JSON atomically (validated first)."""
    text = plan_text(plan)
    p = Path(path)
    with atomic_output(p, overwrite=overwrite) as tmp:
        tmp.write_text(text)
    return p


def run_place(
    objects_path: str | os.PathLike,
    output: str | os.PathLike | None,
    *,
    target: str,
    params: PlannerParams,
    frame_index: int | None = None,
    workspace_table_m: Sequence[float] | None = None,
    overwrite: bool = False,
    rng: int | None = None,
) -> dict[str, Any]:
    """Plan one frame of an objects artifact and write the plan to ``output`` (if given).

    Returns the plan dict (``ecgrasp.plan/1`` plus ``input``).
    """
    if output is not None:
        check_output_path(output, overwrite=overwrite)
    result, _ = plan_frame(
        objects_path,
        target=target,
        params=params,
        frame_index=frame_index,
        workspace_table_m=workspace_table_m,
        rng=rng,
    )
    if output is not None:
        write_plan(output, result.plan, overwrite=overwrite)
    else:
        validate_plan(result.plan)
    return result.plan
