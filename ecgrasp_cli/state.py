"""Process-wide CLI state set by the root callback (only ``--debug``)."""

DEBUG = False
