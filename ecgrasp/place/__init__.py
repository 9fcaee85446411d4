"""Placement of interference objects (BRIEF.md stage 5): pure geometry on lists of ellipses.

- :mod:`ecgrasp.place.constraints`: the one placement checker every method uses;
- :mod:`ecgrasp.place.planner`: interference selection, the moving sequence, the plan;
- :mod:`ecgrasp.place.search`: the field minimum over the valid centres + refinement, ties;
- :mod:`ecgrasp.place.methods`: the placement methods by name (ours and the baselines);
- :mod:`ecgrasp.place.baselines`: rect-apf, rsc and circle placement methods;
- :mod:`ecgrasp.place.dt`: the paper's interference radius Dt;
- :mod:`ecgrasp.place.plan`: building and validating the ``ecgrasp.plan/1`` dict.
"""
