"""ecgrasp: grasp planning in disturbed tabletop scenes with elliptical-cone potential fields.

The package is layered, imports pointing one way:

- algorithms (pure numpy on arrays): :mod:`ecgrasp.camera`, :mod:`ecgrasp.transforms`, and one
  subpackage per pipeline stage;
- I/O (:mod:`ecgrasp.io`): recorded logs, artifacts;
- the command-line interface lives in the separate top-level package ``ecgrasp_cli`` (named
  so that it cannot clash with another distribution's ``cli`` package in site-packages).
"""

__version__ = "0.1.0"
