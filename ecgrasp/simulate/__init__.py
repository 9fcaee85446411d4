"""Simulated Kinect v2 recordings of cluttered tables, with ground truth.

Scene generation (pure, no rendering): :func:`random_layout`, :func:`named_layout` give a frozen
:class:`Scene`; each :class:`SceneObject` gives its true :class:`Footprint` in the table frame.
Rendering (:func:`render_frame`, Open3D ray casting + a time-of-flight noise model) and recording
(:func:`record_scene`, a ROS 2 MCAP like iai_kinect2 writes) import Open3D / mcap lazily;
:func:`read_ground_truth` reads the truth back from such a log.
"""

from __future__ import annotations

from typing import Any

from ecgrasp.simulate.footprint import footprint_distance, footprint_inside
from ecgrasp.simulate.layouts import DT_M, LAYOUT_NAMES, named_layout, random_layout
from ecgrasp.simulate.scene import CATALOGUE, Footprint, ObjectClass, Scene, SceneObject

__all__ = [
    "CATALOGUE",
    "DT_M",
    "LAYOUT_NAMES",
    "Footprint",
    "ObjectClass",
    "Scene",
    "SceneObject",
    "footprint_distance",
    "footprint_inside",
    "named_layout",
    "random_layout",
    "read_ground_truth",
    "record_scene",
    "render_frame",
]


def __getattr__(name: str) -> Any:
    # Heavy parts (open3d, mcap) load on first use.
    if name == "render_frame":
        from ecgrasp.simulate.render import render_frame

        return render_frame
    if name == "record_scene":
        from ecgrasp.simulate.recorder import record_scene

        return record_scene
    if name == "read_ground_truth":
        from ecgrasp.simulate.truth import read_ground_truth

        return read_ground_truth
    raise AttributeError(f"module 'ecgrasp.simulate' has no attribute {name!r}")
