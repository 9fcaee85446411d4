"""Where Rerun viewers listen: the default ports and the gRPC endpoint's path.

Kept apart from :mod:`ecgrasp.viz.recording` so that the command line can show them as option
defaults without importing numpy or rerun.
"""

#: gRPC port of a spawned viewer or of ``--serve-web``'s relay (rerun's own default).
DEFAULT_VIEWER_PORT = 9876
#: HTTP port of ``--serve-web``'s web viewer (rerun's own default).
DEFAULT_WEB_PORT = 9090
#: Path of a viewer's gRPC endpoint: ``/relay`` since rerun 0.47, ``/proxy`` before (still
#: accepted by rerun 0.47).
VIEWER_URL_PATHS = ("/relay", "/proxy")
