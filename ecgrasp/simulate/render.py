"""Render a :class:`~ecgrasp.simulate.scene.Scene` as a Kinect v2 or a RealSense D435 sees it.

Open3D's CPU ray caster (``open3d.t.geometry.RaycastingScene``) intersects the camera rays with
triangle meshes of the table (a board with an edge), the floor below it and every object
(boxes; cylinders with 96 sides; spheres with 48 x 96 facets, < 0.1 mm from the true surface).
Each pixel gets one ray through its centre, and pixels whose 8-neighbourhood sees another
geometry (object, table, floor; all objects are convex, so every depth edge is one of these)
get ``supersample²`` sub-pixel rays as well:

- the centre ray gives the instance mask (object id, 0 = table / floor / nothing) and the
  noise-free depth;
- the sub-pixel rays give the colour (averaged: anti-aliased edges) and the returns from which
  :func:`ecgrasp.simulate.tof_noise.tof_depth` makes the measured depth (flying pixels, noise,
  dropouts); inside a smooth surface every sub-pixel takes the centre sample.

The ``d435`` stream (:mod:`ecgrasp.simulate.realsense`) is an active-stereo camera instead: its
depth is the centre rays' depth made measured by
:func:`ecgrasp.simulate.stereo_noise.stereo_depth`, and each centre ray's surface point is cast
a ray to from both infrared imagers, so that a point one of them cannot see has no reading (the
stereo shadow).

Colour: Lambertian shading, ``albedo (0.35 + 0.65 max(0, n·l) s)`` with one directional light
``l`` and a shadow ray (s = 0 in shadow, else 1); a faint wood grain on the table; Gaussian
pixel noise (σ = 2 of 255). Smooth normals on spheres and cylinders come from the geometry, not
the facets. The colour image is registered to the depth image (same camera, same pixel grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ecgrasp.camera import CameraIntrinsics
from ecgrasp.simulate import kinect, realsense
from ecgrasp.simulate.scene import Scene, SceneObject
from ecgrasp.simulate.stereo_noise import StereoNoiseModel, stereo_depth
from ecgrasp.simulate.tof_noise import TofNoiseModel, tof_depth
from ecgrasp.transforms import invert_transform, rotation_z

#: Light direction (towards the light) in the table frame: above, a little to the front left.
LIGHT_DIR_TABLE = np.array([0.3, 0.4, 1.0]) / np.linalg.norm([0.3, 0.4, 1.0])
AMBIENT = 0.35
COLOR_NOISE_SIGMA = 2.0  # of 255

_CYL_SIDES = 96
_SPHERE_LAT, _SPHERE_LON = 48, 96


def _box_mesh(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box centred on the origin: (8, 3) vertices, (12, 3) triangles (outwards)."""
    sx, sy, sz = half
    v = np.array(
        [[x, y, z] for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)], dtype=np.float64
    )
    # vertex index = 4 ix + 2 iy + iz
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = []
    for a, b, c, d in quads:
        tris += [(a, b, c), (a, c, d)]
    return v, np.array(tris, dtype=np.int64)


def _cylinder_mesh(radius: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder standing on z = 0, axis +Z; circumscribed polygon (faces at ≥ radius)."""
    n = _CYL_SIDES
    r = radius / math.cos(math.pi / n)  # polygon whose faces touch the true circle... at midpoints
    r = (radius + r) / 2  # ... halve the error both ways (max |err| = r (1 - cos(π/n)) / 2)
    ang = 2 * np.pi * np.arange(n) / n
    ring = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    bottom = np.c_[ring, np.zeros(n)]
    top = np.c_[ring, np.full(n, height)]
    v = np.vstack([bottom, top, [[0, 0, 0]], [[0, 0, height]]])
    cb, ct = 2 * n, 2 * n + 1
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris += [(i, j, n + j), (i, n + j, n + i), (ct, n + i, n + j), (cb, j, i)]
    return v, np.array(tris, dtype=np.int64)


def _sphere_mesh(radius: float) -> tuple[np.ndarray, np.ndarray]:
    """UV sphere centred on the origin."""
    nlat, nlon = _SPHERE_LAT, _SPHERE_LON
    theta = np.linspace(0, np.pi, nlat + 1)[1:-1]
    phi = 2 * np.pi * np.arange(nlon) / nlon
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ones = np.ones((1, nlon))
    ring = np.stack([st * np.cos(phi), st * np.sin(phi), ct * ones], axis=-1)
    v = np.vstack([[[0, 0, 1]], ring.reshape(-1, 3), [[0, 0, -1]]]) * radius
    j = np.arange(nlon)
    jn = (j + 1) % nlon
    south = len(v) - 1
    last = 1 + (nlat - 2) * nlon
    caps = [
        np.stack([np.zeros(nlon, int), 1 + j, 1 + jn], 1),
        np.stack([np.full(nlon, south), last + jn, last + j], 1),
    ]
    i0 = 1 + np.arange(nlat - 2)[:, None] * nlon
    a, b = i0 + j, i0 + jn
    c, d = b + nlon, a + nlon
    quads = [np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b], -1).reshape(-1, 3)]
    return v, np.concatenate(caps + quads).astype(np.int64)


def object_mesh(obj: SceneObject) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) float64 vertices in the table frame and (T, 3) int64 triangles of an object."""
    length, width, height = obj.size_m
    cx, cy = obj.center_xy_table_m
    if obj.shape == "box":
        v, t = _box_mesh(np.array([length, width, height]) / 2)
        v = v @ rotation_z(obj.yaw_rad).T + [cx, cy, height / 2]
    elif obj.shape == "cylinder":
        v, t = _cylinder_mesh(length / 2, height)
        v = v + np.array([cx, cy, 0.0])
    else:
        v, t = _sphere_mesh(length / 2)
        v = v + np.array([cx, cy, length / 2])
    return v, t


@dataclass(frozen=True, eq=False)
class CastView:
    """The noise-free ray-cast of a scene from one camera (shared by all frames of a log).

    Attributes
    ----------
    intrinsics : CameraIntrinsics
    T_table_from_camera : ndarray, (4, 4)
    depth_m : ndarray, (H, W) float32
        True depth of each pixel centre, NaN where the ray hits nothing.
    instance_mask : ndarray, (H, W) uint16
        Object id at each pixel centre, 0 = table, floor or nothing.
    sub_depth_m, sub_amplitude, sub_incidence_rad : ndarray, (S, H, W) float32
        Per sub-pixel ray: depth (NaN = no return), IR amplitude ``ρ cos θ / r²``, incidence.
    color_linear : ndarray, (H, W, 3) float32
        Shaded colour in [0, 1], averaged over the sub-pixel rays (before noise).
    stereo : StereoCast or None
        For a stereo stream (``d435``): what its depth noise needs; None for the Kinect.
    """

    intrinsics: CameraIntrinsics
    T_table_from_camera: np.ndarray
    depth_m: np.ndarray
    instance_mask: np.ndarray
    sub_depth_m: np.ndarray
    sub_amplitude: np.ndarray
    sub_incidence_rad: np.ndarray
    color_linear: np.ndarray
    stereo: StereoCast | None = None


@dataclass(frozen=True, eq=False)
class StereoCast:
    """The centre rays' returns of a stereo camera's view.

    Attributes
    ----------
    seen_by_both : ndarray, (H, W) bool
        The pixel centre's surface point is in view of both infrared imagers.
    amplitude : ndarray, (H, W) float32
        Infrared return ``ρ cos θ / r²`` of the centre ray (0 = no surface).
    incidence_rad : ndarray, (H, W) float32
        Incidence angle of the centre ray on its surface.
    """

    seen_by_both: np.ndarray
    amplitude: np.ndarray
    incidence_rad: np.ndarray


@dataclass(frozen=True, eq=False)
class RenderedFrame:
    """One simulated Kinect frame.

    Attributes
    ----------
    color_rgb : ndarray, (H, W, 3) uint8
    depth_m : ndarray, (H, W) float32
        Measured (noisy) depth, NaN = no reading.
    instance_mask : ndarray, (H, W) uint16
        Object id per pixel, 0 = background.
    true_depth_m : ndarray, (H, W) float32
        Noise-free depth of the pixel centres.
    intrinsics : CameraIntrinsics
    T_base_from_camera : ndarray, (4, 4)
    """

    color_rgb: np.ndarray
    depth_m: np.ndarray
    instance_mask: np.ndarray
    true_depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    T_base_from_camera: np.ndarray


def _pixel_rays(
    intr: CameraIntrinsics, T_table_from_camera: np.ndarray, u: np.ndarray, v: np.ndarray
) -> np.ndarray:
    """(M, 6) float32 rays through image points (u, v) (pixel units, 0 = first pixel centre):
    origin, and direction with a unit optical-axis component (so t_hit = depth)."""
    R = T_table_from_camera[:3, :3]
    d_cam = np.stack(
        [(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=np.float64)], -1
    )
    out = np.empty((len(u), 6), dtype=np.float32)
    out[:, :3] = T_table_from_camera[:3, 3]
    out[:, 3:] = d_cam @ R.T
    return out


def _edge_pixels(gid: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels whose 8-neighbourhood sees another geometry (object, table, floor,
    nothing). All objects are convex, so every depth discontinuity lies between two geometries."""
    edge = np.zeros(gid.shape, dtype=bool)
    h, w = gid.shape
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(0, h - dy), slice(max(0, -dx), w - max(0, dx)))
        b = (slice(dy, h), slice(max(0, dx), w - max(0, -dx)))
        diff = gid[a] != gid[b]
        edge[a] |= diff
        edge[b] |= diff
    return edge


def _trace(rc: Any, o3d: Any, scene: Scene, albedo: np.ndarray, rays: np.ndarray) -> dict:
    """Cast (M, 6) rays; per ray: depth (NaN = miss), geometry id (-1 = miss), IR amplitude,
    incidence angle and shaded colour (with a shadow ray towards the light)."""
    ans = rc.cast_rays(o3d.core.Tensor(rays))
    t_hit = ans["t_hit"].numpy()
    miss = ~np.isfinite(t_hit)
    gid_raw = ans["geometry_ids"].numpy().astype(np.int32)
    gid = np.where(miss, 0, gid_raw)
    fnormal = ans["primitive_normals"].numpy()
    dirs = rays[:, 3:]
    t0 = np.where(miss, np.float32(0), t_hit)
    pts = rays[:, :3] + t0[:, None] * dirs
    normals = _smooth_normals(scene, pts, gid, fnormal)
    dot = np.einsum("ij,ij->i", normals, dirs)
    # whatever the winding, the normal faces the viewer
    normals *= np.where(dot > 0, np.float32(-1), np.float32(1))[:, None]
    dnorm = np.sqrt(np.einsum("ij,ij->i", dirs, dirs))
    cos_inc = np.clip(np.abs(dot) / dnorm, 0.0, 1.0)
    rng_m = np.where(miss, np.float32(1), dnorm * t0)
    rho = albedo.mean(axis=1).astype(np.float32)[gid]
    amplitude = np.where(miss, np.float32(0), rho * cos_inc / (rng_m * rng_m))
    light = LIGHT_DIR_TABLE.astype(np.float32)
    lit = normals @ light
    need = np.nonzero((~miss) & (lit > 0))[0]
    shadow = np.zeros(len(t_hit), dtype=bool)
    if len(need):
        origins = pts[need] + np.float32(1e-4) * normals[need]
        srays = np.concatenate([origins, np.broadcast_to(light, origins.shape)], axis=1)
        occ = rc.test_occlusions(o3d.core.Tensor(np.ascontiguousarray(srays))).numpy()
        shadow[need[occ.astype(bool)]] = True
    shade = AMBIENT + (1 - AMBIENT) * np.maximum(lit, 0) * ~shadow
    grain = 1.0 + 0.05 * np.sin(
        2 * np.pi * pts[:, 0] / 0.045 + 2.5 * np.sin(2 * np.pi * pts[:, 1] / 0.6)
    )
    shade = np.where(miss, 0.0, shade * np.where(gid == 1, grain, 1.0)).astype(np.float32)
    return {
        "depth": np.where(miss, np.nan, t_hit).astype(np.float32),
        "gid": np.where(miss, -1, gid_raw),
        "amplitude": amplitude.astype(np.float32),
        "incidence": np.arccos(cos_inc).astype(np.float32),
        "color": albedo.astype(np.float32)[gid] * shade[:, None],
    }


#: The streams the renderer takes: the Kinect v2's two and the RealSense D435's aligned one.
STREAMS = (*kinect.RESOLUTIONS, realsense.STREAM, realsense.STREAM_HD)


def stream_intrinsics(resolution: str) -> CameraIntrinsics:
    """Intrinsics of a stream of :data:`STREAMS` (``sd``, ``qhd`` or ``d435``)."""
    if resolution == realsense.STREAM:
        return realsense.COLOR_INTRINSICS
    if resolution == realsense.STREAM_HD:
        return realsense.COLOR_INTRINSICS_HD
    if resolution not in kinect.RESOLUTIONS:
        raise ValueError(f"resolution must be one of {STREAMS}, got {resolution!r}")
    return kinect.intrinsics_for(resolution)


def _seen_by_both_imagers(rc: Any, o3d: Any, T_table_from_camera: np.ndarray, pts: np.ndarray):
    """(M,) bool: table-frame points (NaN = none) that both infrared imagers of the D435 see,
    each tested with a ray from the imager that stops 3 mm short of the point."""
    seen = np.isfinite(pts[:, 0])
    idx = np.flatnonzero(seen)
    for imager_in_color in (realsense.LEFT_IMAGER_IN_COLOR_M, realsense.RIGHT_IMAGER_IN_COLOR_M):
        origin = T_table_from_camera[:3, :3] @ imager_in_color + T_table_from_camera[:3, 3]
        d = pts[idx] - origin
        far = 1.0 - 0.003 / np.sqrt(np.einsum("ij,ij->i", d, d))
        rays = np.concatenate([np.broadcast_to(origin, d.shape), d], axis=1).astype(np.float32)
        occ = rc.test_occlusions(
            o3d.core.Tensor(np.ascontiguousarray(rays)), tnear=0.0, tfar=float(far.min())
        ).numpy()
        # tfar is one number for all rays: the stop short of each point is redone per ray
        if occ.any():
            hit = np.flatnonzero(occ)
            ans = rc.cast_rays(o3d.core.Tensor(np.ascontiguousarray(rays[hit])))
            occ[hit] = ans["t_hit"].numpy() < far[hit]
        seen[idx[occ.astype(bool)]] = False
    return seen


def cast_view(scene: Scene, *, resolution: str = "sd", supersample: int = 2) -> CastView:
    """Ray-cast the scene from the Kinect's ``sd`` (depth) or ``qhd`` (colour) camera, or from
    the RealSense D435's colour camera (``d435``, with its imagers' stereo shadows).

    Parameters
    ----------
    scene : Scene
    resolution : {"sd", "qhd", "d435", "d435_hd"}
    supersample : int
        ``supersample x supersample`` sub-pixel rays per pixel (≥ 1).
    """
    import open3d as o3d

    intr = stream_intrinsics(resolution)
    T_table_from_base = invert_transform(scene.T_base_from_table)
    T_table_from_camera = T_table_from_base @ scene.T_base_from_camera_for(resolution)

    rc = o3d.t.geometry.RaycastingScene()
    # geometry kinds: 0 = floor, 1 = table, 2+ = objects in id order
    x0, y0, x1, y1 = scene.table_extent_table_m
    th = scene.table_thickness_m
    meshes = [
        _box_mesh(np.array([4.0, 4.0, 0.01])),
        _box_mesh(np.array([(x1 - x0) / 2, (y1 - y0) / 2, th / 2])),
    ]
    meshes[0] = (
        meshes[0][0] + [(x0 + x1) / 2, (y0 + y1) / 2, scene.floor_z_table_m - 0.01],
        meshes[0][1],
    )
    meshes[1] = (meshes[1][0] + [(x0 + x1) / 2, (y0 + y1) / 2, -th / 2], meshes[1][1])
    meshes += [object_mesh(o) for o in scene.objects]
    for v, t in meshes:
        rc.add_triangles(
            o3d.core.Tensor(v.astype(np.float32)), o3d.core.Tensor(t.astype(np.uint32))
        )
    albedo = np.array(
        [scene.floor_color_rgb, scene.table_color_rgb, *(o.color_rgb for o in scene.objects)],
        dtype=np.float64,
    )
    h, w = intr.height, intr.width
    # 1. one ray through every pixel centre: mask, true depth, and where the surfaces change
    vv, uu = np.mgrid[0:h, 0:w]
    centre_rays = _pixel_rays(intr, T_table_from_camera, uu.ravel() * 1.0, vv.ravel() * 1.0)
    centre = _trace(rc, o3d, scene, albedo, centre_rays)
    stereo = None
    if resolution in (realsense.STREAM, realsense.STREAM_HD):
        pts = centre_rays[:, :3] + centre["depth"][:, None] * centre_rays[:, 3:]
        stereo = StereoCast(
            seen_by_both=_seen_by_both_imagers(rc, o3d, T_table_from_camera, pts).reshape(h, w),
            amplitude=centre["amplitude"].reshape(h, w),
            incidence_rad=centre["incidence"].reshape(h, w),
        )
    depth_c = centre["depth"].reshape(h, w)
    gid_c = centre["gid"].reshape(h, w)
    mask = np.where(gid_c >= 2, gid_c - 1, 0).astype(np.uint16)
    # 2. supersample x supersample sub-pixel rays where the pixel may straddle an edge; a pixel
    #    inside one smooth surface gets its centre sample for every sub-pixel (the mean depth
    #    over a planar patch is its centre depth)
    s = max(1, int(supersample))
    grid = (np.arange(s) + 0.5) / s - 0.5
    offsets = np.array([[du, dv] for dv in grid for du in grid])
    n_sub = len(offsets)
    edge_idx = np.flatnonzero(_edge_pixels(gid_c)) if s > 1 else np.zeros(0, int)
    sub = {k: np.repeat(v[None], n_sub, axis=0) for k, v in centre.items() if k != "gid"}
    if len(edge_idx):
        eu = (edge_idx % w)[None, :] + offsets[:, :1]
        ev = (edge_idx // w)[None, :] + offsets[:, 1:]
        traced = _trace(
            rc, o3d, scene, albedo, _pixel_rays(intr, T_table_from_camera, eu.ravel(), ev.ravel())
        )
        for k in sub:
            sub[k][:, edge_idx] = traced[k].reshape(n_sub, len(edge_idx), *traced[k].shape[1:])
    return CastView(
        intrinsics=intr,
        T_table_from_camera=T_table_from_camera,
        depth_m=depth_c,
        instance_mask=mask,
        sub_depth_m=sub["depth"].reshape(n_sub, h, w),
        sub_amplitude=sub["amplitude"].reshape(n_sub, h, w),
        sub_incidence_rad=sub["incidence"].reshape(n_sub, h, w),
        color_linear=sub["color"].reshape(n_sub, h, w, 3).mean(axis=0).astype(np.float32),
        stereo=stereo,
    )


def _smooth_normals(scene: Scene, pts: np.ndarray, gid: np.ndarray, fnormal: np.ndarray):
    """Unit normals: true ones for spheres and cylinder sides, facet normals elsewhere."""
    n = fnormal.copy()
    for o in scene.objects:
        if o.shape == "box":
            continue
        sel = np.nonzero(gid == o.id + 1)[0]
        if not len(sel):
            continue
        cx, cy = o.center_xy_table_m
        p = pts[sel]
        if o.shape == "sphere":
            d = p - np.array([cx, cy, o.size_m[0] / 2], dtype=p.dtype)
        else:
            d = fnormal[sel].copy()
            side = np.abs(d[:, 2]) < 0.5
            d[side, 0] = p[side, 0] - cx
            d[side, 1] = p[side, 1] - cy
            d[side, 2] = 0.0
        n[sel] = d / np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
    return n


def render_frame(
    scene: Scene,
    *,
    resolution: str = "sd",
    rng: int | np.random.Generator | None = None,
    view: CastView | None = None,
    noise: TofNoiseModel | StereoNoiseModel | None = None,
) -> RenderedFrame:
    """One noisy Kinect (``sd``, ``qhd``) or RealSense (``d435``) frame of ``scene``.

    Parameters
    ----------
    scene : Scene
    resolution : {"sd", "qhd", "d435", "d435_hd"}
        Ignored when ``view`` is given: the view's stream is rendered.
    rng : seed or Generator
        Noise of this frame (depth and colour).
    view : CastView, optional
        A :func:`cast_view` of the same scene and resolution, to reuse across frames.
    noise : TofNoiseModel or StereoNoiseModel, optional
        The depth noise of the view's camera (time-of-flight for the Kinect, stereo for d435).
    """
    gen = np.random.default_rng(rng)
    v = view if view is not None else cast_view(scene, resolution=resolution)
    if v.stereo is not None:
        if noise is not None and not isinstance(noise, StereoNoiseModel):
            raise TypeError("a d435 view takes a StereoNoiseModel")
        st = v.stereo
        depth = stereo_depth(
            v.depth_m, st.seen_by_both, st.amplitude, st.incidence_rad, rng=gen, model=noise
        )
        resolution = realsense.STREAM  # (both D435 streams: the scene's camera pose)
    else:
        if noise is not None and not isinstance(noise, TofNoiseModel):
            raise TypeError("a Kinect view takes a TofNoiseModel")
        depth = tof_depth(v.sub_depth_m, v.sub_amplitude, v.sub_incidence_rad, rng=gen, model=noise)
    col = v.color_linear * 255.0 + gen.normal(0.0, COLOR_NOISE_SIGMA, v.color_linear.shape)
    color = np.clip(np.rint(col), 0, 255).astype(np.uint8)
    return RenderedFrame(
        color_rgb=color,
        depth_m=depth,
        instance_mask=v.instance_mask,
        true_depth_m=v.depth_m,
        intrinsics=v.intrinsics,
        T_base_from_camera=scene.T_base_from_camera_for(resolution),
    )
