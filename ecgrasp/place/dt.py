"""The paper's interference radius Dt (BRIEF.md stage 5).

Under the paper's rule (``--interference dt``) every object whose centre lies within Dt of the
target's centre is in the way and is moved. The planner's default (``[place] dt_m``) and the
simulator's ground truth (which objects lie within Dt) both read it from here.
"""

#: Dt, metres: the paper's value
DT_M = 0.15
