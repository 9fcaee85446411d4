"""A headless Rerun web viewer: the ``rerun`` executable as a relay that serves its web viewer.

For a machine without a display (a lab server, a container, over SSH): ``ecgrasp view ...
--serve-web`` starts ``rerun --serve-web`` bound to this machine, streams the recording to its
gRPC relay (which keeps it for viewers that connect later) and prints the http address to open
in a browser; the viewer runs until Ctrl-C. With a ``.rrd`` file it serves that file instead.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import tempfile
import time
import urllib.parse
from pathlib import Path
from types import TracebackType

from ecgrasp.viz.ports import DEFAULT_VIEWER_PORT, DEFAULT_WEB_PORT
from ecgrasp.viz.recording import ViewerError, viewer_executable, viewer_url

#: Seconds to wait for the viewer's two ports to accept connections.
START_TIMEOUT_S = 20.0


def port_is_free(port: int, *, host: str = "127.0.0.1") -> bool:
    """Whether nothing listens on ``host:port`` (TCP) now."""
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex((host, int(port))) != 0


class WebViewer:
    """``rerun --serve-web`` in a child process; a context manager that stops it on exit.

    Parameters
    ----------
    web_port : int
        HTTP port of the web viewer.
    grpc_port : int
        Port of the gRPC relay the recording is streamed to.
    rrd_path : path-like, optional
        Serve this recording instead of waiting for one to be streamed.
    host : str
        Address to bind; the default accepts connections from this machine only.
    """

    def __init__(
        self,
        *,
        web_port: int = DEFAULT_WEB_PORT,
        grpc_port: int = DEFAULT_VIEWER_PORT,
        rrd_path: str | os.PathLike | None = None,
        host: str = "127.0.0.1",
    ) -> None:
        self.web_port = int(web_port)
        self.grpc_port = int(grpc_port)
        self.rrd_path = None if rrd_path is None else Path(rrd_path)
        self.host = host
        self._proc: subprocess.Popen[bytes] | None = None
        self._log = None

    @property
    def grpc_url(self) -> str:
        """The relay's gRPC url, to stream a recording to (``--rerun-url`` form)."""
        return viewer_url(self.grpc_port, host=self.host)

    @property
    def url(self) -> str:
        """The address to open in a browser: the web viewer, connected to the relay."""
        query = urllib.parse.urlencode({"url": self.grpc_url})
        return f"http://{self.host}:{self.web_port}/?{query}"

    def __enter__(self) -> WebViewer:
        exe = viewer_executable()
        if exe is None:
            raise ViewerError("the `rerun` executable of rerun-sdk is missing; run `make setup`")
        for what, port in (("--web-port", self.web_port), ("--grpc-port", self.grpc_port)):
            if not port_is_free(port, host=self.host):
                raise ViewerError(f"port {port} is in use on {self.host}: pick another {what}")
        cmd = [exe]
        if self.rrd_path is not None:
            cmd.append(str(self.rrd_path))
        cmd += [
            "--serve-web",
            "--bind",
            self.host,
            "--port",
            str(self.grpc_port),
            "--web-viewer-port",
            str(self.web_port),
        ]
        # The viewer's own log lines go to a file: on failure its last line says why.
        self._log = tempfile.TemporaryFile()
        env = {**os.environ, "RUST_LOG": os.environ.get("RUST_LOG", "warn")}
        try:
            # Its own process group: ``rerun`` on PATH is a Python wrapper that runs the real
            # binary as a child, and stopping must reach both.
            self._proc = subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=self._log,
                stderr=self._log,
                env=env,
                start_new_session=True,
            )
        except OSError as err:
            self._cleanup()
            raise ViewerError(f"cannot start the Rerun web viewer: {err}") from err
        deadline = time.monotonic() + START_TIMEOUT_S
        while any(port_is_free(p, host=self.host) for p in (self.web_port, self.grpc_port)):
            if self._proc.poll() is not None or time.monotonic() > deadline:
                why = self._last_log_line() or f"exit code {self._proc.poll()}"
                self._stop()
                raise ViewerError(f"the Rerun web viewer did not start: {why}")
            time.sleep(0.05)
        return self

    def wait(self) -> int:
        """Block until the viewer exits (Ctrl-C or SIGTERM end it); its exit code."""
        assert self._proc is not None, "use WebViewer as a context manager"
        return self._proc.wait()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._stop()

    def _last_log_line(self) -> str:
        if self._log is None:
            return ""
        self._log.seek(0)
        lines = [ln.strip() for ln in self._log.read().decode("utf-8", "replace").splitlines()]
        lines = [ln for ln in lines if ln]
        return lines[-1][-300:] if lines else ""

    def _stop(self) -> None:
        if self._proc is not None:
            self._signal_group(signal.SIGTERM)
            try:
                self._proc.wait(timeout=5)
                self._wait_group_gone(timeout_s=5.0)
            except subprocess.TimeoutExpired:
                self._signal_group(signal.SIGKILL)
                self._proc.wait()
        self._cleanup()

    def _wait_group_gone(self, *, timeout_s: float) -> None:
        # The wrapper's child (the real viewer) may outlive it by a moment, holding the ports.
        assert self._proc is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                os.killpg(self._proc.pid, 0)
            except (ProcessLookupError, PermissionError):
                return
            time.sleep(0.02)
        raise subprocess.TimeoutExpired(cmd="rerun", timeout=timeout_s)

    def _signal_group(self, sig: signal.Signals) -> None:
        assert self._proc is not None
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(self._proc.pid, sig)

    def _cleanup(self) -> None:
        if self._log is not None:
            with contextlib.suppress(OSError):
                self._log.close()
            self._log = None
