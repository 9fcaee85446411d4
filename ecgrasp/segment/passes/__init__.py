"""The segmentation passes that rewrite the clusters' labels, one module each.

A *rewrite* pass takes the label image of the clusters' bounding box and returns a new one
(merges and splits): ``merge_overlapping``, ``split_bridged``, ``merge_rims``,
``merge_fragments``, ``merge_occluded``, ``split_touching``, ``split_stacked``. Each module has
one frozen ``Params`` dataclass holding the pass's thresholds; its ``run(labels, box, runs)``
is the pass (:class:`ecgrasp.segment.passes.box.RewritePass`). ``segment_frame`` builds the
list from the configuration (a pass whose params are ``None`` is off) and runs it in order,
timing each by its ``name`` into ``SegmentResult.timings_ms``. A new rewrite heuristic is one
new module here and one entry in :func:`ecgrasp.segment.segmenter.rewrite_passes`.

The algorithms stay in the modules named for them (``cluster.py``, ``touching.py``...); a pass
module is the interface: what it reads from the frame, its parameters, its name.
"""
