"""``ecgrasp info LOG``: describe the RGB-D streams of a recorded log."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from ecgrasp_cli.output import JsonOpt, emit_json, say, warn
from ecgrasp_cli.reader_options import ColorTopicOpt, DepthTopicOpt, ExtrinsicsOpt, InfoTopicOpt


def _human(d: dict) -> list[str]:
    c, dp, ci = d["color"], d["depth"], d["camera_info"]
    k = d["intrinsics"]
    span = d["time_span"]
    lines = [
        f"{d['path']}  ({d['format']}, {d['size_bytes'] / 1e6:.1f} MB)",
        f"  frames      {d['frame_count']} x {d['width']}x{d['height']}  "
        f"(streams chosen by: {d['selected_by']})",
        f"  colour      {c['topic']}  {c['type'].rsplit('/', 1)[-1]} {c['encoding']}  "
        f"{c['width']}x{c['height']}  x{c['count']}"
        + ("  (resized to the depth size)" if d["color_resized"] else ""),
        f"  depth       {dp['topic']}  {dp['type'].rsplit('/', 1)[-1]} {dp['encoding']}  "
        f"{dp['width']}x{dp['height']}  x{dp['count']}  frame {dp['frame_id'] or '-'}",
        f"  camera_info {ci['topic']}  x{ci['count']}" if ci else "  camera_info none",
        f"  intrinsics  fx {k['fx']:.3f}  fy {k['fy']:.3f}  cx {k['cx']:.3f}  cy {k['cy']:.3f}"
        f"  ({d['intrinsics_source']})",
        f"  time span   {span['duration_s']:.3f} s  (start {span['start_ns']} ns)",
    ]
    chosen = {c["topic"], dp["topic"]}
    others = [
        t
        for t, v in d["topics"].items()
        if t not in chosen
        and not t.startswith("/ecgrasp/")
        and v["type"].endswith(("/Image", "/CompressedImage"))
    ]
    if others:
        more = f" (+{len(others) - 6} more)" if len(others) > 6 else ""
        lines.append(f"  other images {', '.join(others[:6])}{more}")
    e = d["extrinsics"]
    if e:
        t = [row[3] for row in e["T_base_from_camera"][:3]]
        lines.append(
            f"  extrinsics  {e['source']}: {e['base_frame']} <- {e['camera_frame'] or 'camera'}"
            f"  t = ({t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}) m"
        )
    else:
        lines.append("  extrinsics  none (the table frame will come from the plane)")
    if d.get("scenes") is not None:
        spans = [
            str(s["first_frame"]) if s["frames"] == 1 else f"{s['first_frame']}-{s['last_frame']}"
            for s in d["scenes"]
        ]
        more = f" (+{len(spans) - 12} more)" if len(spans) > 12 else ""
        lines.append(f"  scenes      {len(spans)}: frames {', '.join(spans[:12])}{more}")
    return lines


def info(
    log: Annotated[
        Path,
        typer.Argument(help="ROS 2 .mcap file, rosbag2 directory (metadata.yaml) or ROS 1 .bag."),
    ],
    json_out: JsonOpt = False,
    color_topic: ColorTopicOpt = None,
    depth_topic: DepthTopicOpt = None,
    info_topic: InfoTopicOpt = None,
    extrinsics: ExtrinsicsOpt = None,
    intrinsics: Annotated[
        str | None,
        typer.Option(
            "--intrinsics",
            help="fx,fy,cx,cy[,width,height] in pixels, or a YAML/JSON file; overrides "
            "camera_info.",
        ),
    ] = None,
    pair_tolerance_ms: Annotated[
        float,
        typer.Option("--pair-tolerance-ms", min=0.0, help="Largest colour-depth stamp gap paired."),
    ] = 20.0,
) -> None:
    """Describe a recorded RGB-D log: streams, frames, intrinsics, time span, extrinsics,
    scenes (runs of frames of one static scene, which `place` may fuse).

    Example: ecgrasp info ../shared/realdata/ros/uois_rgbd_ros2 --json
    """
    from ecgrasp.errors import EcgraspError
    from ecgrasp.io.extrinsics import parse_intrinsics
    from ecgrasp.io.log_info import log_scenes
    from ecgrasp.io.log_reader import open_log

    K = parse_intrinsics(intrinsics) if intrinsics else None
    with open_log(
        log,
        color_topic=color_topic,
        depth_topic=depth_topic,
        info_topic=info_topic,
        extrinsics_path=extrinsics,
        intrinsics=K,
        pair_tolerance_ms=pair_tolerance_ms,
    ) as rgbd:
        info_rec = rgbd.describe()
        try:
            scenes = log_scenes(rgbd)
        except EcgraspError as err:  # a frame that does not decode: the scan's facts still hold
            scenes = None
            info_rec = replace(info_rec, warnings=[*info_rec.warnings, f"scenes not listed: {err}"])
        d = replace(info_rec, scenes=scenes).to_dict()
    if json_out:
        emit_json(d)
        return
    for line in _human(d):
        say(line)
    for w in d["warnings"]:
        warn(w)


def register(app: typer.Typer) -> None:
    app.command("info")(info)
