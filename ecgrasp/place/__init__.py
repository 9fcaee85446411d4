"""Placement of interference objects (BRIEF.md stage 5): pure geometry on lists of ellipses.

- :mod:`ecgrasp.place.constraints`: the one placement checker every method uses;
- :mod:`ecgrasp.place.planner`: interference selection, field minimum + refinement, the plan;
- :mod:`ecgrasp.place.baselines`: rect-apf, rsc and circle placement methods;
- :mod:`ecgrasp.place.plan`: building and validating the ``ecgrasp.plan/1`` dict.
"""
