"""Placement of interference objects (BRIEF.md stage 5): pure geometry on lists of ellipses.

- :mod:`ecgrasp.place.constraints`: the one placement checker every method uses;
- :mod:`ecgrasp.place.feasible`: the grid test of which centres are free (the searches');
- :mod:`ecgrasp.place.planner`: interference selection, the moving sequence, the plan
  (``run_planner``), over :mod:`~ecgrasp.place.params` (``PlannerParams``),
  :mod:`~ecgrasp.place.scene` (the objects as the planner moves them),
  :mod:`~ecgrasp.place.target` (which object the target names; the pixel snap),
  :mod:`~ecgrasp.place.moves` (one move), :mod:`~ecgrasp.place.dt_mode` and
  :mod:`~ecgrasp.place.gripper_mode` (the two interference modes) and
  :mod:`~ecgrasp.place.result` (the stage records and the plan result);
- :mod:`ecgrasp.place.search`: the field minimum over the valid centres + refinement, ties;
- :mod:`ecgrasp.place.methods`: the placement methods by name (ours and the baselines);
- :mod:`ecgrasp.place.baselines`: rect-apf, rsc and circle placement methods;
- :mod:`ecgrasp.place.dt`: the paper's interference radius Dt;
- :mod:`ecgrasp.place.plan`: building and validating the ``ecgrasp.plan/1`` dict.
"""
