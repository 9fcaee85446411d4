"""Rerun visualisation of every pipeline stage: a sink that only reads results.

This is the only ecgrasp package that imports ``rerun``, and it does so inside the modules that
log (``recording``, ``log_*``, ``blueprint``, ``view``), never here: ``import ecgrasp.viz`` stays
light. The entity tree the recordings use is described in :mod:`ecgrasp.viz.entities`.
"""
