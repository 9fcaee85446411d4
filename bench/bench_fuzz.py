"""Byte-level mutation fuzz of the log readers: ``open_log`` + ``describe()`` + ``frames()``.

Seeds: the real logs under ``../shared/realdata/ros`` (ROS 1 bag, rosbag2 directory with MCAP
storage), the simulated sample log (``sample_data/experiment3.mcap``) and tiny generated MCAP and
ROS 1 logs. Mutations (seeded, ``--seed``):

- ``truncate``: cut the file at a random offset;
- ``flip``: 1-16 random bytes, half the time in the first/last 4 KiB (headers, schemas, summary);
- ``run``: overwrite 8-256 bytes with random bytes;
- ``splice``: copy one random range of the file over another (duplicated records, bad lengths);
- ``schema``: overwrite a word of a message definition (``uint32``, ``height``, ``Image``...)
  with random letters of the same length: a wrong schema;
- ``size``: overwrite an image's encoded height/width with 100000 (absurd sizes);
- generated ``wrong_type`` logs (CameraInfo on the image topic, Image on the info topic) and
  ``absurd`` logs (image headers of 100000 x 100000, steps that overflow 32 bits, 0 x 0, camera
  info of 100000 x 100000) for MCAP and ROS 1.

Then ``--hostile`` seeded hostile inputs (issue 20), round-robin over :data:`HOSTILE`'s classes:
a named pipe, a link to a character device, a link loop, rosbag2 metadata with an alias bomb or
nesting thousands deep, bag data paths that climb out or links that lead out of the bag, camera
infos with a focal length <= 0 or non-finite or a principal point far outside the image,
non-finite ``/tf_static``, compressed images over the per-image budget (a few kB of PNG for up to
50 Mpx), negative header stamps, and tables at 0.3-13.4 Mpx, within the budget (``at_budget``,
compressed PNG colour and depth: they must read). Each class has the words its one-line error
must contain; an error without them (or a read where an error is due) is a ``misleading``
finding.

``--place``: the logs that read (one case in ``--place-every``, a seeded draw, and every
``at_budget`` one)
are then planned in the worker as ``ecgrasp place LOG --target id:1`` would (the default
pipeline, detector on; the plan validated against ``ecgrasp.plan/1``; an EcgraspError such as
"no target" is an expected outcome). A case after which the worker's peak
resident memory first exceeds :data:`MEMORY_BUDGET_MB` (1.5 GB, issue 20) is an
``over_memory`` finding.

``--jobs`` worker processes (default: one per core) run the cases in parallel, each case with its
own seeded random stream (``[seed, case index]``), so a case is the same whatever ran beside it.
Every case runs in a worker process with ``signal.alarm`` (``--timeout`` s) and an address-space
limit (``--mem-gib``), watched by the parent (a case that does not answer in ``timeout + 10`` s
is a hang; the worker is restarted). Outcomes: ``read`` (frames decoded, shapes consistent),
``error`` (an EcgraspError of one line), or a finding: ``crash`` (any other exception, e.g. a
MemoryError from allocating an absurd image), ``hang``, ``multiline`` (an error message of more
than one line), ``noise`` (stray output on stdout/stderr), ``bad_frame``, ``misleading`` (a
hostile input's error names the wrong cause), ``over_memory``. There must be none.
Prints cases/s per seed and mutation, writes ``bench/results/fuzz.json``, exits 1 on a finding.

Run: ``.venv/bin/python bench/bench_fuzz.py [--cases 600] [--hostile 220] [--jobs N] [--place]``;
the issue-20 run is ``--cases 3000 --hostile 7100 --place --place-every 3`` (10,116 cases).
"""

from __future__ import annotations

import argparse
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
REALDATA = ROOT.parent / "shared" / "realdata" / "ros"
MUTATIONS = ("truncate", "flip", "run", "splice", "schema", "size")
SCHEMA_WORDS = (b"uint32", b"height", b"width", b"encoding", b"Image", b"string", b"uint8[]")
FINDINGS = ("crash", "hang", "multiline", "noise", "bad_frame", "misleading", "over_memory")
#: issue 20: the peak resident memory of ``place`` on any input, with the defaults
MEMORY_BUDGET_MB = 1536
#: hostile inputs (issue 20) by class, each with the words its one-line error must contain
#: (None: it must read, with a warning)
HOSTILE = {
    "fifo": "is a named pipe (FIFO)",
    "device": "is a character device",
    "link_loop": "is a loop of symbolic links",
    "yaml_aliases": "YAML aliases",
    "yaml_depth": "nests deeper than",
    "bag_path_escape": "not inside the bag directory",
    "bag_link_out": "leads out of the bag directory",
    "bad_intrinsics": "are not a camera",
    "bad_tf": "/tf_static",
    "over_budget": "over the per-image budget",
    "negative_stamps": None,
    "at_budget": None,
}
ABSURD = 100_000


# --------------------------------------------------------------------------------------------
# worker: reads case paths on stdin, answers one JSON line per case on the protocol descriptor
# --------------------------------------------------------------------------------------------


def _place_case(path: str, cfg) -> dict:
    """``ecgrasp place LOG --target id:1`` in this process (the default pipeline, detector on):
    the plan validated against ``ecgrasp.plan/1``; an EcgraspError is an expected outcome."""
    from ecgrasp.errors import EcgraspError
    from ecgrasp.place.plan import validate_plan
    from ecgrasp.stages.pipeline import run_pipeline

    try:
        result = run_pipeline(path, config=cfg, target="id:1")
        validate_plan(result.plan)
        return {"place": "plan", "place_status": str(result.plan.get("status"))}
    except EcgraspError as err:
        msg = str(err)
        if "\n" in msg.strip():
            return {"outcome": "multiline", "detail": f"place: {msg[:300]}"}
        return {"place": "error", "place_detail": msg[:300]}


def _worker(mem_gib: float, timeout_s: int) -> int:
    import resource
    import signal
    import traceback

    if mem_gib > 0:
        lim = int(mem_gib * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    cap = tempfile.TemporaryFile()  # noqa: SIM115 - lives as long as the worker
    os.dup2(cap.fileno(), 1)
    os.dup2(cap.fileno(), 2)
    sys.stdout = os.fdopen(1, "w", buffering=1)
    sys.stderr = os.fdopen(2, "w", buffering=1)

    from ecgrasp.config import load_config
    from ecgrasp.errors import EcgraspError
    from ecgrasp.io.log_reader import open_log

    cfg = load_config()

    class _Hang(BaseException):
        pass

    def _alarm(signum, frame):
        raise _Hang()

    signal.signal(signal.SIGALRM, _alarm)
    for line in sys.stdin:
        path, _, place = line.rstrip("\n").partition("\t")
        if not path:
            continue
        cap.seek(0)
        cap.truncate()
        rec: dict = {"frames": 0}
        rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        signal.alarm(timeout_s)
        try:
            with open_log(path) as log:
                log.describe().to_dict()
                _ = log.metadata, log.warnings
                for fr in log.frames():
                    h, w = fr.depth_m.shape
                    ok = (
                        fr.color_rgb.shape == (h, w, 3)
                        and fr.color_rgb.dtype == np.uint8
                        and fr.depth_m.dtype == np.float32
                        and (fr.intrinsics.width, fr.intrinsics.height) == (w, h)
                    )
                    if not ok:
                        rec["outcome"] = "bad_frame"
                        rec["detail"] = (
                            f"color {fr.color_rgb.shape} {fr.color_rgb.dtype}, depth "
                            f"{fr.depth_m.shape} {fr.depth_m.dtype}, intrinsics "
                            f"{fr.intrinsics.width}x{fr.intrinsics.height}"
                        )
                        break
                    rec["frames"] += 1
            rec.setdefault("outcome", "read")
            if place == "place" and rec["outcome"] == "read" and rec["frames"]:
                rec.update(_place_case(path, cfg))
        except EcgraspError as err:
            msg = str(err)
            rec["outcome"] = "multiline" if "\n" in msg.strip() else "error"
            rec["detail"] = msg[:300]
        except _Hang:
            rec["outcome"] = "hang"
            rec["detail"] = f"no answer within {timeout_s} s (alarm)"
        except BaseException as err:  # a finding, reported
            rec["outcome"] = "crash"
            tb = traceback.extract_tb(err.__traceback__)
            where = f"{Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else "?"
            rec["detail"] = f"{type(err).__name__}: {str(err)[:200]} at {where}"
        finally:
            signal.alarm(0)
        sys.stdout.flush()
        sys.stderr.flush()
        cap.seek(0)
        noise = cap.read(300)
        if noise and rec["outcome"] in ("read", "error"):
            rec["outcome"] = "noise"
            rec["detail"] = noise.decode("utf-8", "replace")
        # the worker's peak resident memory so far (KiB on Linux): a case that made it grow
        # past the others shows here first
        rec["peak_rss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
        if rec["peak_rss_mb"] > MEMORY_BUDGET_MB >= rss_before and rec["outcome"] in (
            "read",
            "error",
        ):
            rec["outcome"] = "over_memory"
            rec["detail"] = f"peak {rec['peak_rss_mb']:.0f} MB > {MEMORY_BUDGET_MB} MB"
        proto.write(json.dumps(rec) + "\n")
    return 0


class Worker:
    """A worker process with a watchdog; restarted after a hang."""

    def __init__(self, mem_gib: float, timeout_s: int) -> None:
        self.args = [
            sys.executable,
            __file__,
            "--worker",
            "--mem-gib",
            str(mem_gib),
            "--timeout",
            str(timeout_s),
        ]
        self.timeout_s = timeout_s
        self.proc: subprocess.Popen | None = None

    def _start(self) -> None:
        self.proc = subprocess.Popen(
            self.args,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            cwd=ROOT,
            bufsize=1,
        )

    def run(self, path: Path, *, place: bool = False) -> dict:
        """Read ``path`` (and plan it when ``place`` and it reads) in the worker."""
        if self.proc is None or self.proc.poll() is not None:
            self._start()
        assert self.proc.stdin and self.proc.stdout
        self.proc.stdin.write(f"{path}\t{'place' if place else ''}\n")
        self.proc.stdin.flush()
        # the first case also pays the worker's imports
        ready, _, _ = select.select([self.proc.stdout], [], [], self.timeout_s + 10)
        line = self.proc.stdout.readline() if ready else ""
        if not line:
            died = self.proc.poll()
            self.close()
            if died is not None:
                return {"outcome": "crash", "detail": f"worker died (exit {died})", "frames": 0}
            return {"outcome": "hang", "detail": "worker did not answer (killed)", "frames": 0}
        return json.loads(line)

    def close(self) -> None:
        if self.proc is not None:
            if self.proc.poll() is None:
                self.proc.kill()
            self.proc.wait()
            self.proc = None


# --------------------------------------------------------------------------------------------
# seeds and mutations
# --------------------------------------------------------------------------------------------


def _make_generated(dir_: Path) -> list[tuple[str, Path]]:
    """Tiny MCAP/ROS 1 logs, and logs with wrong message types and absurd image sizes."""
    sys.path.insert(0, str(ROOT / "tests" / "io"))
    import rgbd_logs as logs

    out = []
    tf = [("base_link", "camera_color_optical_frame", np.eye(4))]
    for fmt, suffix in (("mcap", ".mcap"), ("ros1", ".bag")):
        p = dir_ / f"tiny_{fmt}{suffix}"
        kw = {"chunk_size": 2000, "compression": "none"} if fmt == "mcap" else {}
        logs.write_rgbd_log(p, fmt=fmt, n_frames=3, tf=tf, **kw)
        out.append((f"tiny-{fmt}", p))
    return out


def _special_logs(dir_: Path) -> list[tuple[str, Path]]:
    """Whole logs that are wrong by construction: types on the wrong topics, absurd sizes."""
    import rgbd_logs as logs

    color_t, depth_t, info_t = logs.REALSENSE
    K = logs.intrinsics()
    rgb, depth_mm = logs.scene()
    t = logs.T0
    fr = "camera_color_optical_frame"
    color = logs.image_fields(rgb, "rgb8", t_ns=t, frame_id=fr)
    depth = logs.image_fields(depth_mm, "16UC1", t_ns=t, frame_id=fr)
    info = logs.camera_info_fields(K, t_ns=t, frame_id=fr)
    big_info = {**info, "height": ABSURD, "width": ABSURD}
    variants = {
        "wrong_type_color": [(color_t, logs.INFO, info), (depth_t, logs.IMAGE, depth)],
        "wrong_type_info": [
            (color_t, logs.IMAGE, color),
            (depth_t, logs.IMAGE, depth),
            (info_t, logs.IMAGE, color),
        ],
        "absurd_color": [
            (color_t, logs.IMAGE, {**color, "height": ABSURD, "width": ABSURD, "step": 3 * ABSURD}),
            (depth_t, logs.IMAGE, depth),
            (info_t, logs.INFO, info),
        ],
        "absurd_depth": [
            (color_t, logs.IMAGE, color),
            (depth_t, logs.IMAGE, {**depth, "height": ABSURD, "width": ABSURD, "step": 2 * ABSURD}),
            (info_t, logs.INFO, info),
        ],
        "overflow_step": [
            (color_t, logs.IMAGE, {**color, "height": 2**31, "step": 2**31}),
            (depth_t, logs.IMAGE, depth),
            (info_t, logs.INFO, info),
        ],
        "zero_size": [
            (color_t, logs.IMAGE, {**color, "height": 0, "width": 0, "step": 0, "data": b""}),
            (depth_t, logs.IMAGE, {**depth, "height": 0, "width": 0, "step": 0, "data": b""}),
            (info_t, logs.INFO, info),
        ],
        "absurd_info": [
            (color_t, logs.IMAGE, color),
            (depth_t, logs.IMAGE, depth),
            (info_t, logs.INFO, big_info),
        ],
        "unknown_encoding": [
            (color_t, logs.IMAGE, {**color, "encoding": "yuv422_weird"}),
            (depth_t, logs.IMAGE, {**depth, "encoding": "64FC7"}),
            (info_t, logs.INFO, info),
        ],
    }
    out = []
    for fmt, suffix in (("mcap", ".mcap"), ("ros1", ".bag")):
        for name, msgs in variants.items():
            p = dir_ / f"{name}_{fmt}{suffix}"
            try:
                with logs.writer(fmt, p) as w:
                    for k in range(2):
                        for topic, dtype, fields in msgs:
                            w.write(topic, dtype, fields, t + k * logs.SEC // 10)
            except Exception as err:  # the writer itself refuses: nothing to fuzz
                print(f"  (skip {name} {fmt}: writer refused: {err})", file=sys.stderr)
                p.unlink(missing_ok=True)
                continue
            out.append((f"{name}-{fmt}", p))
    return out


def _hostile_case(kind: str, case_dir: Path, g: np.random.Generator) -> Path:
    """One seeded hostile input of class ``kind`` (:data:`HOSTILE`) under ``case_dir``."""
    import rgbd_logs as logs

    from ecgrasp.camera import CameraIntrinsics

    if kind == "fifo":
        p = case_dir / f"pipe{g.integers(1000)}.mcap"
        os.mkfifo(p)
        return p
    if kind == "device":
        p = case_dir / "dev.mcap"
        p.symlink_to(str(g.choice(["/dev/null", "/dev/zero", "/dev/urandom"])))
        return p
    if kind == "link_loop":
        names = [case_dir / f"l{k}.bag" for k in range(int(g.integers(1, 4)))]
        for a, b in zip(names, names[1:] + names[:1], strict=True):
            a.symlink_to(b)
        return names[0]
    if kind.startswith("yaml") or kind.startswith("bag_"):
        bag = case_dir / "bag"
        bag.mkdir()
        logs.write_rgbd_log(bag / "bag_0.mcap", n_frames=1)
        files = "    - bag_0.mcap\n"
        extra = ""
        if kind == "yaml_aliases":
            n = int(g.integers(13, 40))  # 8 levels of n: more than the 100 aliases allowed
            extra = "  a0: &a0 [lol, lol]\n" + "".join(
                f"  a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * n)}]\n" for k in range(1, 9)
            )
        elif kind == "yaml_depth":
            d = int(g.integers(70, 5000))
            extra = "  deep: " + "[" * d + "]" * d + "\n"
        elif kind == "bag_path_escape":
            files = f"    - {g.choice(['../x.mcap', '/etc/hostname', 'a/../../x.mcap'])}\n"
        elif kind == "bag_link_out":
            logs.write_rgbd_log(case_dir / "outside.mcap", n_frames=1)
            (bag / "out.mcap").symlink_to(case_dir / "outside.mcap")
            files = "    - out.mcap\n"
        (bag / "metadata.yaml").write_text(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
            f"  relative_file_paths:\n{files}{extra}"
        )
        return bag
    fmt = str(g.choice(["mcap", "ros1"]))
    p = case_dir / ("log.mcap" if fmt == "mcap" else "log.bag")
    if kind == "bad_intrinsics":
        K = logs.intrinsics()
        field = str(g.choice(["fx", "fy", "cx", "cy"]))
        scale = float(g.uniform(0.5, 2.0))
        if field in ("fx", "fy"):  # no focal length <= 0 or non-finite
            value = float(g.choice([-30.0, 0.0, np.nan, np.inf, -np.inf, -1e9])) * scale
        else:  # no principal point non-finite or half an image or more outside it
            value = float(g.choice([np.nan, np.inf, -np.inf, 1e9, -1e9, 100.0, -50.0])) * scale
        bad = CameraIntrinsics(**{**K.to_dict(), field: value})
        logs.write_rgbd_log(p, fmt=fmt, n_frames=1, camera=bad)
    elif kind == "bad_tf":
        T = np.eye(4)
        T[int(g.integers(3)), int(g.integers(4))] = float(g.choice([np.nan, np.inf, -np.inf]))
        logs.write_rgbd_log(
            p, fmt=fmt, n_frames=1, tf=[("base_link", "camera_color_optical_frame", T)]
        )
    elif kind == "over_budget":
        import cv2

        w = int(g.integers(4300, 8192)) // 4 * 4
        _, png = cv2.imencode(".png", np.zeros((w * 3 // 4, w, 3), np.uint8))
        fid = "camera_color_optical_frame"
        color_t, depth_t, info_t = logs.REALSENSE
        _, depth = logs.scene(32, 24)
        with logs.writer(fmt, p) as wr:
            t = logs.T0
            wr.write(
                color_t,
                logs.COMPRESSED,
                logs.compressed_fields(png, "png", t_ns=t, frame_id=fid),
                t,
            )
            info = logs.camera_info_fields(logs.intrinsics(), t_ns=t, frame_id=fid)
            wr.write(info_t, logs.INFO, info, t)
            wr.write(
                depth_t, logs.IMAGE, logs.image_fields(depth, "16UC1", t_ns=t, frame_id=fid), t
            )
    elif kind == "at_budget":
        import cv2

        # a table seen from above at 0.3-13.4 Mpx (4:3), within the per-image budget: it must
        # read, and with --place be planned within the memory budget
        w = int(g.integers(632, 4226)) // 4 * 4
        h = w * 3 // 4
        K = CameraIntrinsics(
            width=w, height=h, fx=0.9 * w, fy=0.9 * w, cx=w / 2 - 0.5, cy=h / 2 - 0.5
        )
        # a plane 1 m away tilted by 30 degrees: 1 / z = (n_y y' + n_z) / d, and a box 6 cm high
        yy = (np.arange(h, dtype=np.float64)[:, None] - K.cy) / K.fy
        z = 1.0 / (np.sin(np.radians(30)) * yy + np.cos(np.radians(30)))
        z = np.broadcast_to(z, (h, w)).copy()
        r0, r1, c0, c1 = h * 2 // 5, h * 3 // 5, w * 2 // 5, w * 3 // 5
        z[r0:r1, c0:c1] -= 0.06
        # its side facing the camera (below its top in the image): from the top down to the table
        band = max(h // 20, 2)
        ramp = np.linspace(0.0, 1.0, band)[:, None]
        top = z[r1 - 1, c0:c1]
        z[r1 : r1 + band, c0:c1] = top + ramp * (z[r1 : r1 + band, c0:c1] - top)
        depth_mm = np.round(z * 1000).astype(np.uint16)
        rgb = np.full((h, w, 3), 150, np.uint8)
        rgb[r0 : r1 + band, c0:c1] = (200, 40, 40)
        _, png_c = cv2.imencode(".png", rgb[:, :, ::-1])
        _, png_d = cv2.imencode(".png", depth_mm)
        head = np.array([0], "<i4").tobytes() + np.array([0.0, 0.0], "<f4").tobytes()
        color_t, depth_t, info_t = logs.KINECT2_SD
        with logs.writer(fmt, p) as wr:
            t = logs.T0
            f_c = logs.compressed_fields(
                png_c.tobytes(), "bgr8; png compressed bgr8", t_ns=t, frame_id="ir"
            )
            wr.write(color_t + "/compressed", logs.COMPRESSED, f_c, t)
            f_d = logs.compressed_fields(
                head + png_d.tobytes(), "16UC1; compressedDepth png", t_ns=t, frame_id="ir"
            )
            wr.write(depth_t + "/compressedDepth", logs.COMPRESSED, f_d, t)
            wr.write(info_t, logs.INFO, logs.camera_info_fields(K, t_ns=t, frame_id="ir"), t)
    elif kind == "negative_stamps":
        fid = "camera_color_optical_frame"
        color_t, depth_t, info_t = logs.REALSENSE
        rgb, depth = logs.scene(32, 24, rng=int(g.integers(1000)))
        sec = -int(g.integers(1, 2**31 - 1))
        with logs.writer(fmt, p) as wr:
            t = logs.T0
            for topic, arr, enc in ((color_t, rgb, "rgb8"), (depth_t, depth, "16UC1")):
                f = logs.image_fields(arr, enc, t_ns=t, frame_id=fid)
                if fmt == "mcap":
                    f["header"]["stamp"] = {"sec": sec, "nanosec": 0}
                wr.write(topic, logs.IMAGE, f, t)
            info = logs.camera_info_fields(logs.intrinsics(), t_ns=t, frame_id=fid)
            wr.write(info_t, logs.INFO, info, t)
    else:
        raise ValueError(kind)
    return p


def _size_offsets(data: bytes) -> list[int]:
    """Offsets of little-endian (height, width) uint32 pairs of the images in ``data``."""
    offs = []
    for h, w in ((424, 512), (480, 640), (24, 32), (540, 960), (1080, 1920)):
        pat = np.array([h, w], "<u4").tobytes()
        pat_be = np.array([h, w], ">u4").tobytes()  # is_bigendian images, rare
        for p in (pat, pat_be):
            start = 0
            while len(offs) < 64:
                k = data.find(p, start)
                if k < 0:
                    break
                offs.append(k)
                start = k + 1
    return offs


def mutate(data: bytes, kind: str, g: np.random.Generator) -> bytes:
    b = bytearray(data)
    n = len(b)
    if kind == "truncate":
        return bytes(b[: int(g.integers(0, n))])
    if kind == "flip":
        for _ in range(int(g.integers(1, 17))):
            if g.random() < 0.5 and n > 8192:
                k = (
                    int(g.integers(0, 4096))
                    if g.random() < 0.5
                    else n - 1 - int(g.integers(0, 4096))
                )
            else:
                k = int(g.integers(0, n))
            b[k] ^= 1 << int(g.integers(0, 8))
        return bytes(b)
    if kind == "run":
        m = int(g.integers(8, 257))
        at = int(g.integers(0, max(n - m, 1)))
        b[at : at + m] = g.bytes(m)[: n - at]
        return bytes(b)
    if kind == "splice":
        m = int(g.integers(16, 4097))
        src = int(g.integers(0, max(n - m, 1)))
        dst = int(g.integers(0, max(n - m, 1)))
        b[dst : dst + m] = data[src : src + m]
        return bytes(b)
    if kind == "schema":
        hits = []
        for w in SCHEMA_WORDS:
            start = 0
            while len(hits) < 400:
                k = data.find(w, start)
                if k < 0:
                    break
                hits.append((k, len(w)))
                start = k + 1
        if not hits:
            return mutate(data, "flip", g)
        k, m = hits[int(g.integers(0, len(hits)))]
        b[k : k + m] = bytes(g.integers(97, 123, size=m).astype(np.uint8))
        return bytes(b)
    if kind == "size":
        offs = _size_offsets(data)
        if not offs:
            return mutate(data, "flip", g)
        k = offs[int(g.integers(0, len(offs)))]
        which = int(g.integers(0, 3))  # height, width, or both
        big = np.array([ABSURD], "<u4").tobytes()
        if which in (0, 2):
            b[k : k + 4] = big
        if which in (1, 2):
            b[k + 4 : k + 8] = big
        return bytes(b)
    raise ValueError(kind)


def _seeds(work: Path) -> list[tuple[str, Path]]:
    seeds = []
    bag1 = REALDATA / "uois_rgbd_ros1.bag"
    bag2 = REALDATA / "uois_rgbd_ros2"
    if bag1.is_file():
        seeds.append(("real-ros1-bag", bag1))
    if bag2.is_dir():
        seeds.append(("real-rosbag2", bag2))
    sample = ROOT / "sample_data" / "experiment3.mcap"
    if sample.is_file():
        seeds.append(("sim-mcap", sample))
    seeds.extend(_make_generated(work))
    return seeds


def _write_case(seed_path: Path, mutated: bytes, case_dir: Path) -> Path:
    """The mutated copy (for a rosbag2 directory: its MCAP is mutated, metadata.yaml kept)."""
    if seed_path.is_dir():
        d = case_dir / "bag"
        d.mkdir()
        mcap = next(seed_path.glob("*.mcap"))
        shutil.copy(seed_path / "metadata.yaml", d / "metadata.yaml")
        (d / mcap.name).write_bytes(mutated)
        return d
    p = case_dir / f"case{seed_path.suffix}"
    p.write_bytes(mutated)
    return p


def _seed_bytes(seed_path: Path) -> bytes:
    if seed_path.is_dir():
        return next(seed_path.glob("*.mcap")).read_bytes()
    return seed_path.read_bytes()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=600, help="mutated cases over all seeds")
    ap.add_argument("--hostile", type=int, default=220, help="hostile inputs over the classes")
    ap.add_argument("--timeout", type=int, default=20, help="seconds per case before a hang")
    ap.add_argument("--mem-gib", type=float, default=4.0, help="address-space limit per worker")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--jobs", type=int, default=os.cpu_count() or 1, help="worker processes run in parallel"
    )
    ap.add_argument(
        "--place",
        action="store_true",
        help="also plan the logs that read (place --target id:1, detector on) in the worker",
    )
    ap.add_argument(
        "--place-every",
        type=int,
        default=1,
        help="with --place: plan one case in N, drawn per case (the at_budget ones all)",
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, default=ROOT / "bench" / "results" / "fuzz.json")
    args = ap.parse_args()
    if args.worker:
        return _worker(args.mem_gib, args.timeout)

    stats: dict[str, dict] = {}
    findings: list[dict] = []
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_fuzz_") as tmp:
        work = Path(tmp)
        seeds = _seeds(work)
        plan: list[tuple[str, Path, str | None]] = []
        for name, p in _special_logs(work):
            plan.append((name, p, None))
        per_seed = max(args.cases // max(len(seeds), 1), 1)
        for name, p in seeds:
            plan.extend((name, p, MUTATIONS[k % len(MUTATIONS)]) for k in range(per_seed))
        kinds = list(HOSTILE)
        plan.extend(("hostile", work, kinds[k % len(kinds)]) for k in range(args.hostile))
        cache = {p: _seed_bytes(p) for name, p, kind in plan if kind and name != "hostile"}
        local = threading.local()
        workers: list[Worker] = []
        lock = threading.Lock()

        def one(i: int) -> tuple[int, str, float, dict]:
            name, seed_path, kind = plan[i]
            w = getattr(local, "worker", None)
            if w is None:  # one worker process per thread, warmed (imports) before timing
                w = local.worker = Worker(args.mem_gib, args.timeout)
                with lock:
                    workers.append(w)
                w.run(seeds[-1][1], place=args.place)
            g = np.random.default_rng([args.seed, i])  # each case its own seeded stream
            case_dir = work / f"c{i}"
            case_dir.mkdir()
            if kind is None:
                path = seed_path
            elif name == "hostile":
                path = _hostile_case(kind, case_dir, g)
            else:
                path = _write_case(seed_path, mutate(cache[seed_path], kind, g), case_dir)
            t0 = time.perf_counter()
            # a seeded draw per case (i % N would plan the same mutation kinds only: they are
            # assigned round-robin)
            draw = np.random.default_rng([args.seed, i, 1]).random()
            place = args.place and (kind == "at_budget" or draw < 1.0 / max(args.place_every, 1))
            rec = w.run(path, place=place)
            seconds = time.perf_counter() - t0
            if name == "hostile" and rec["outcome"] in ("read", "error"):
                want = HOSTILE[kind]
                said = rec.get("detail", "")
                if (want is None and rec["outcome"] != "read") or (
                    want is not None and (rec["outcome"] != "error" or want not in said)
                ):
                    rec = {**rec, "outcome": "misleading", "detail": f"expected {want!r}: {said}"}
            if rec["outcome"] in FINDINGS:
                keep = ROOT / "bench" / "results" / "fuzz_findings"
                keep.mkdir(parents=True, exist_ok=True)
                dst = keep / f"{i:04d}_{name}_{kind}{seed_path.suffix}"
                if path.is_dir():
                    shutil.copytree(path, dst, dirs_exist_ok=True, symlinks=True)
                elif path.is_file():
                    shutil.copy(path, dst)
            shutil.rmtree(case_dir, ignore_errors=True)
            return i, f"{name}/{kind or 'generated'}", seconds, rec

        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            for done, (i, key, seconds, rec) in enumerate(pool.map(one, range(len(plan))), 1):
                st = stats.setdefault(
                    key, {"cases": 0, "seconds": 0.0, "outcomes": {}, "peak_rss_mb": 0.0}
                )
                st["peak_rss_mb"] = max(st["peak_rss_mb"], float(rec.get("peak_rss_mb", 0.0)))
                st["seconds"] += seconds
                st["cases"] += 1
                st["outcomes"][rec["outcome"]] = st["outcomes"].get(rec["outcome"], 0) + 1
                if "place" in rec:  # --place: plans made / expected errors of the planned logs
                    pl = st.setdefault("place", {})
                    pl[rec["place"]] = pl.get(rec["place"], 0) + 1
                if rec["outcome"] in FINDINGS:
                    findings.append({"case": key, "index": i, **rec})
                if done % 500 == 0:
                    print(f"  {done}/{len(plan)} cases", file=sys.stderr, flush=True)
        for w in workers:
            w.close()
    wall = time.perf_counter() - t_all

    print(f"\nreader fuzz: {sum(s['cases'] for s in stats.values())} cases, seed {args.seed}")
    print(
        f"{'seed/mutation':<34} {'cases':>5} {'cases/s':>8} {'read':>5} {'error':>6} "
        f"{'plans':>5} {'place errors':>12} findings"
    )
    for key, st in stats.items():
        o = st["outcomes"]
        pl = st.get("place", {})
        bad = sum(v for k, v in o.items() if k in FINDINGS)
        rate = st["cases"] / st["seconds"] if st["seconds"] else 0.0
        print(
            f"{key:<34} {st['cases']:>5} {rate:>8.1f} {o.get('read', 0):>5} "
            f"{o.get('error', 0):>6} {pl.get('plan', 0):>5} {pl.get('error', 0):>12} {bad}"
        )
    total = sum(s["cases"] for s in stats.values())
    print(
        f"total: {total} cases in {wall:.0f} s ({total / wall:.1f} cases/s), "
        f"{len(findings)} findings (crash/hang/multi-line error/stray output/bad frame/"
        f"misleading/over {MEMORY_BUDGET_MB} MB); "
        f"{sum(s.get('place', {}).get('plan', 0) for s in stats.values())} plans made; "
        f"worker peak memory "
        f"{max((v['peak_rss_mb'] for v in stats.values()), default=0.0):.0f} MB"
    )
    for f in findings[:20]:
        print(f"  FINDING {f['case']} #{f['index']}: {f['outcome']}: {f.get('detail', '')}")
    result = {
        "topic": "fuzz",
        "seed": args.seed,
        "cases": total,
        "wall_s": round(wall, 1),
        "cases_per_s": round(total / wall, 2),
        "timeout_s": args.timeout,
        "jobs": args.jobs,
        "peak_rss_mb": max((v["peak_rss_mb"] for v in stats.values()), default=0.0),
        "mem_gib": args.mem_gib,
        "place": args.place,
        "place_every": args.place_every if args.place else None,
        "memory_budget_mb": MEMORY_BUDGET_MB,
        "per_case": {
            k: {**v, "cases_per_s": round(v["cases"] / v["seconds"], 2) if v["seconds"] else None}
            for k, v in stats.items()
        },
        "findings": findings,
        "note": (
            "shared, loaded 2-core machine; cases/s = open_log + describe + all frames per case"
            + (
                ", then the default place (--target id:1) on each log that read"
                if args.place
                else ""
            )
        ),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main())
