"""Screenshots of the Rerun viewer on the sample scene and on one real uois frame.

Runs the stages (detect, segment, fit-ellipses, field, place) in-process, writes one .rrd per
scene with ``ecgrasp.viz``, serves each with ``rerun RRD --serve-web`` and photographs the web
viewer with headless Chromium (software WebGL through SwiftShader: no GPU needed). Writes
``docs/images/viz_sample_scene.png`` and ``docs/images/viz_uois_frame.png``.

    .venv/bin/python bench/viz_screenshots.py [--out docs/images] [--keep DIR]

Needs ``chromium`` on PATH (``apt-get install -y chromium``). It is not a benchmark (it is not
named ``bench_*.py``, so ``make bench`` does not run it); on this 2-core machine it takes about
three minutes, most of it Chromium rendering in software.
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data" / "experiment3.mcap"
UOIS = ROOT.parent / "shared" / "realdata" / "ros" / "uois_rgbd_ros2"


def _rerun_binary() -> str:
    """The viewer binary itself (``.venv/bin/rerun`` is a Python wrapper that would outlive a
    terminate of its own process)."""
    import rerun_cli

    return str(Path(rerun_cli.__file__).parent / "rerun")


WINDOW = (1600, 900)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _nearest_id(objects_path: Path, xy: np.ndarray) -> int:
    from ecgrasp.io.artifact import read_artifact

    tab = read_artifact(objects_path).frames[0].tables["objects"]
    d = np.hypot(*(tab["center_table_m"][:, :2] - xy).T)
    return int(tab["id"][int(np.argmin(d))])


def record_scene(log: Path, work: Path, *, name: str, target_xy: np.ndarray | None) -> Path:
    """Run every stage on frame 0 of ``log`` and write ``work/<name>.rrd``; returns its path."""
    from ecgrasp.place.planner import PlannerParams
    from ecgrasp.stages.detect import run_detect
    from ecgrasp.stages.field import run_field
    from ecgrasp.stages.fit import run_fit
    from ecgrasp.stages.place import run_place
    from ecgrasp.stages.segment import run_segment
    from ecgrasp.viz.view import view_files

    det, seg, obj = work / f"{name}_det.mcap", work / f"{name}_seg.mcap", work / f"{name}_obj.mcap"
    field, plan = work / f"{name}_field.mcap", work / f"{name}_plan.json"
    run_detect(log, det, frames=[0], overwrite=True)
    run_segment(log, seg, detections_path=det, frames=[0], overwrite=True)
    run_fit(seg, obj, overwrite=True)
    if target_xy is None:
        # No ground truth: the object nearest the middle of the table's objects.
        from ecgrasp.io.artifact import read_artifact

        c = read_artifact(obj).frames[0].tables["objects"]["center_table_m"][:, :2]
        target_xy = np.median(c, axis=0)
    target = f"id:{_nearest_id(obj, target_xy)}"
    params = PlannerParams()
    run_field(obj, field, target=target, params=params, frame_index=0, overwrite=True)
    summary = run_place(obj, plan, target=target, params=params, frame_index=0, overwrite=True)
    rrd = work / f"{name}.rrd"
    view_files([det, seg, obj, field, plan], log_path=log, rrd_path=rrd, overwrite=True)
    print(f"{name}: target {target}, plan {summary.get('status')}, {rrd}", flush=True)
    return rrd


class _DevTools:
    """A minimal Chrome DevTools Protocol client over one websocket (stdlib only)."""

    def __init__(self, ws_url: str) -> None:
        import base64
        import os
        from urllib.parse import urlparse

        u = urlparse(ws_url)
        self.sock = socket.create_connection((u.hostname, u.port), timeout=400)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET {u.path} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                "Sec-WebSocket-Version: 13\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.sock.recv(1)
        if b" 101 " not in head.split(b"\r\n")[0]:
            raise RuntimeError(f"DevTools websocket refused: {head[:80]!r}")
        self.next_id = 0

    def _recv_exact(self, n: int) -> bytes:
        buf = b""
        while len(buf) < n:
            chunk = self.sock.recv(n - len(buf))
            if not chunk:
                raise RuntimeError("DevTools websocket closed")
            buf += chunk
        return buf

    def _recv_message(self) -> bytes:
        data = b""
        while True:
            b0, b1 = self._recv_exact(2)
            n = b1 & 0x7F
            if n == 126:
                n = int.from_bytes(self._recv_exact(2), "big")
            elif n == 127:
                n = int.from_bytes(self._recv_exact(8), "big")
            data += self._recv_exact(n)
            if b0 & 0x80:
                return data

    def call(self, method: str, **params: object) -> dict:
        import os

        self.next_id += 1
        payload = json.dumps({"id": self.next_id, "method": method, "params": params}).encode()
        mask = os.urandom(4)
        n = len(payload)
        header = bytes([0x81])
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 65536:
            header += bytes([0x80 | 126]) + n.to_bytes(2, "big")
        else:
            header += bytes([0x80 | 127]) + n.to_bytes(8, "big")
        masked = bytes(b ^ mask[k % 4] for k, b in enumerate(payload))
        self.sock.sendall(header + mask + masked)
        while True:
            msg = json.loads(self._recv_message())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"DevTools {method}: {msg['error']}")
                return msg.get("result", {})

    def close(self) -> None:
        self.sock.close()


def _wait_port(port: int, timeout_s: float) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise RuntimeError(f"nothing listens on port {port} after {timeout_s} s")


def _looks_rendered(png: bytes) -> bool:
    """A loaded viewer has panels and data: many distinct colours, not one loading screen."""
    import cv2

    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        return False
    small = (img[::4, ::4] // 16).reshape(-1, 3)
    return len(np.unique(small, axis=0)) > 200


def _same(a: bytes, b: bytes) -> bool:
    """Two captures look alike (mean absolute difference under 1 grey level)."""
    import cv2

    ia = cv2.imdecode(np.frombuffer(a, np.uint8), cv2.IMREAD_GRAYSCALE)
    ib = cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_GRAYSCALE)
    if ia is None or ib is None or ia.shape != ib.shape:
        return False
    return float(np.mean(np.abs(ia.astype(np.int16) - ib.astype(np.int16)))) < 1.0


def screenshot(rrd: Path, png: Path, *, settle_s: float = 20.0, attempts: int = 12) -> None:
    """Serve ``rrd`` with the Rerun web viewer and photograph it with headless Chromium.

    Chromium's own ``--screenshot`` fires on *virtual* time, often before the viewer's wasm has
    compiled; so the page is opened with remote debugging and captured over the DevTools
    protocol after real time has passed, again until the image shows a loaded viewer.
    """
    import base64
    import urllib.request

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("chromium is not installed: apt-get install -y chromium")
    web, grpc, devtools = _free_port(), _free_port(), _free_port()
    server = subprocess.Popen(
        [
            _rerun_binary(),
            str(rrd),
            "--serve-web",
            "--web-viewer-port",
            str(web),
            "--port",
            str(grpc),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    browser = None
    try:
        _wait_port(web, 30)
        url = f"http://127.0.0.1:{web}/?url=" + quote(
            f"rerun+http://localhost:{grpc}/proxy", safe=""
        )
        with tempfile.TemporaryDirectory() as profile:
            browser = subprocess.Popen(
                [
                    chromium,
                    "--headless",
                    "--no-sandbox",
                    "--use-angle=swiftshader",
                    "--enable-unsafe-swiftshader",
                    "--disable-background-networking",
                    "--disable-component-update",
                    "--no-first-run",
                    "--disable-sync",
                    f"--user-data-dir={profile}",
                    f"--window-size={WINDOW[0]},{WINDOW[1]}",
                    f"--remote-debugging-port={devtools}",
                    url,
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            _wait_port(devtools, 30)
            time.sleep(1.0)
            with urllib.request.urlopen(f"http://127.0.0.1:{devtools}/json/list") as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            cdp = _DevTools(pages[0]["webSocketDebuggerUrl"])
            try:
                data, previous = b"", None
                for _ in range(attempts):
                    time.sleep(settle_s)
                    shot = cdp.call("Page.captureScreenshot", format="png")
                    data = base64.b64decode(shot["data"])
                    # Loaded = a viewer with content that no longer changes between captures
                    # (data streams in for a while on a slow machine).
                    if _looks_rendered(data) and previous is not None and _same(previous, data):
                        break
                    previous = data
                else:
                    print(f"warning: {png.name} may show the viewer still loading", flush=True)
                png.write_bytes(data)
            finally:
                cdp.close()
    finally:
        if browser is not None:
            browser.terminate()
            browser.wait(timeout=10)
        server.terminate()
        server.wait(timeout=10)
    print(f"wrote {png}", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    ap.add_argument("--keep", type=Path, default=None, help="Keep the artifacts and .rrd here.")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        from ecgrasp.simulate import read_ground_truth

        scene = read_ground_truth(SAMPLE).scene
        target = next(o for o in scene.objects if o.id == scene.target_id)
        jobs = [
            ("sample_scene", SAMPLE, np.asarray(target.center_xy_table_m)),
            ("uois_frame", UOIS, None),
        ]
        for name, log, xy in jobs:
            rrd = record_scene(log, work, name=name, target_xy=xy)
            screenshot(rrd, args.out / f"viz_{name}.png")
        (work / "done.json").write_text(json.dumps({"images": [j[0] for j in jobs]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
