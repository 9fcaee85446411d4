"""The segmentation passes, one module each, of three kinds.

A *rewrite* pass takes the label image of the clusters' bounding box and returns a new one
(merges and splits): ``merge_overlapping``, ``split_bridged``, ``merge_rims``,
``merge_fragments``, ``merge_occluded``, ``split_touching``, ``split_stacked``; its
``run(labels, box, runs)`` is :class:`ecgrasp.segment.passes.box.RewritePass`.

A *find* pass looks at the readings no object holds and returns new objects there:
``find_sparse`` (sparse, noisy readings, before the size filter), ``find_dark`` (black
objects the depth camera barely reads), ``find_coloured`` (objects of a hue of their own),
``find_flat`` (flat things of their own colour, after the size filter); its
``run(objects, free, frame)`` is :class:`ecgrasp.segment.passes.find.FindPass`.

A *reject* pass looks at the clusters still kept and drops those that are no objects, each
with its reason: the size filter's ``reject_short`` (too few points 1 cm high),
``reject_small`` (too small a seen area), ``reject_low`` (small and low), ``reject_smear``
(mixed pixels behind an edge) and ``reject_table_edge`` (the table's own far edge), and the
board's on the connected components (``reject_below``, ``reject_hanging``, ``reject_beyond``,
``reject_rim``: ``standing.py`` runs them, on ``feet.FootClusters``); its
``run(clusters, ok)`` is :class:`ecgrasp.segment.passes.reject.RejectPass`, the dropped
clusters go to ``SegmentResult.rejected`` with the pass's name as their rule.

Each module has one frozen ``Params`` dataclass holding all the pass's thresholds (those the
flat ``[segment]`` keys set, and its own with their defaults and one line of ``meanings``
each: settings ``[segment.<name>]``, ``segment/pass_knobs.py``; each field is named for the
keyword of the algorithm it sets, ``thresholds.thresholds(self)`` hands them all on), and its
``name`` (the key of its time in ``SegmentResult.timings_ms``).
``segment_frame`` builds the lists from the configuration (a pass whose params are ``None`` is
off) and runs them in order. A new heuristic of either kind is one new module here and one
entry in :func:`ecgrasp.segment.pass_order.rewrite_passes`, ``find_passes`` or
``reject_passes``.

The small passes hold their algorithm (``merge_overlapping``, ``split_bridged``, ``merge_rims``,
``merge_fragments``, ``find_sparse``); the larger ones keep it in the module named for it
(``touching.py``, ``stacked.py``, ``occlusion.py``, ``dark.py``, ``coloured.py``, ``flat.py``),
and the pass module is the interface: what it reads from the frame, its parameters, its name.
"""
