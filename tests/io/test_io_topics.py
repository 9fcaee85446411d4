"""Topic discovery presets and overrides."""

from __future__ import annotations

from ecgrasp.io.topics import Selection, base_topic, select_topics

C, D = "color", "depth"


def test_kinect2_prefers_sd_and_matches_any_namespace():
    roles = {
        f"/k2_head/{r}/image_{kind}_rect": role
        for r in ("hd", "qhd", "sd")
        for kind, role in (("color", C), ("depth", D))
    }
    infos = [f"/k2_head/{r}/camera_info" for r in ("hd", "qhd", "sd")]
    sel = select_topics(roles, infos)
    assert sel == Selection(
        "/k2_head/sd/image_color_rect",
        "/k2_head/sd/image_depth_rect",
        "/k2_head/sd/camera_info",
        "iai_kinect2 sd",
    )


def test_azure_kinect_and_realsense_presets():
    sel = select_topics(
        {"/rgb/image_raw": C, "/depth_to_rgb/image_raw": D, "/depth/image_raw": D},
        ["/rgb/camera_info", "/depth/camera_info"],
    )
    assert (sel.color, sel.depth, sel.info, sel.preset) == (
        "/rgb/image_raw",
        "/depth_to_rgb/image_raw",
        "/rgb/camera_info",
        "Azure Kinect",
    )
    sel = select_topics(
        {
            "/camera/camera/color/image_raw": C,
            "/camera/camera/depth/image_rect_raw": D,
            "/camera/camera/aligned_depth_to_color/image_raw": D,
        },
        ["/camera/camera/aligned_depth_to_color/camera_info"],
    )
    assert sel.depth == "/camera/camera/aligned_depth_to_color/image_raw"
    assert sel.info == "/camera/camera/aligned_depth_to_color/camera_info"
    assert sel.preset == "RealSense"


def test_compressed_variants_and_raw_preferred():
    roles = {
        "/camera/color/image_raw/compressed": C,
        "/camera/aligned_depth_to_color/image_raw/compressedDepth": D,
    }
    sel = select_topics(roles, ["/camera/color/camera_info"])
    assert sel.color == "/camera/color/image_raw/compressed"
    assert sel.depth == "/camera/aligned_depth_to_color/image_raw/compressedDepth"
    roles["/camera/color/image_raw"] = C
    assert select_topics(roles, []).color == "/camera/color/image_raw"
    assert base_topic("/a/image/compressedDepth") == "/a/image"


def test_two_cameras_pick_the_first_with_a_note():
    roles = {f"/{n}/color/image_raw": C for n in ("cam_b", "cam_a")}
    roles |= {f"/{n}/aligned_depth_to_color/image_raw": D for n in ("cam_b", "cam_a")}
    sel = select_topics(roles, [])
    assert sel.color == "/cam_a/color/image_raw"
    assert "several RealSense cameras found" in sel.notes[0] and "/cam_b" in sel.notes[0]
    sel = select_topics(roles, [], color_topic="/cam_b/color/image_raw")
    assert sel.depth == "/cam_b/aligned_depth_to_color/image_raw" and sel.notes == ()


def test_single_pair_fallback_and_failures():
    sel = select_topics({"/x/rgb": C, "/x/z": D}, ["/x/camera_info", "/y/camera_info"])
    assert (sel.color, sel.depth, sel.info, sel.preset) == (
        "/x/rgb",
        "/x/z",
        "/x/camera_info",
        "single pair",
    )
    assert select_topics({"/x/rgb": C}, []) == "no depth"
    assert select_topics({"/x/z": D}, []) == "no color"
    assert select_topics({"/a": C, "/b": C, "/z": D}, []) == "ambiguous"
    sel = select_topics({"/a": C, "/b": C, "/z": D}, [], color_topic="/b")
    assert (sel.color, sel.depth, sel.preset) == ("/b", "/z", "options")


def test_openni_registered_depth():
    roles = {
        "/camera/rgb/image_rect_color": C,
        "/camera/depth/image_raw": D,
        "/camera/depth_registered/hw_registered/image_rect_raw": D,
    }
    sel = select_topics(roles, ["/camera/rgb/camera_info", "/camera/depth/camera_info"])
    assert (sel.color, sel.depth, sel.info, sel.preset) == (
        "/camera/rgb/image_rect_color",
        "/camera/depth_registered/hw_registered/image_rect_raw",
        "/camera/rgb/camera_info",
        "OpenNI",
    )
