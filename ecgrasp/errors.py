"""The exception family of ecgrasp.

Expected failures (no table plane, no feasible placement, ...) are *values* returned by the
algorithms. Exceptions are for surprises and bad input, one class per layer, all deriving from
:class:`EcgraspError` so that the CLI can turn any of them into one line on stderr and exit 1.
"""


class EcgraspError(Exception):
    """Base of every error ecgrasp raises on purpose; its message is one user-facing line."""


class LogReadError(EcgraspError):
    """A recorded RGB-D log cannot be read: missing, truncated, corrupt or unsupported."""


class ArtifactError(EcgraspError):
    """A stage artifact (MCAP/NPZ) cannot be read or written."""


class ConfigError(EcgraspError):
    """A configuration value, option or calibration file is invalid."""


class DetectorError(EcgraspError):
    """The object detector cannot be loaded or run (missing weights, bad checksum, ...)."""
