"""Optimal-design problems of flapping flight, declared on :mod:`flapopt.ocp`.

:mod:`~flapopt.design.skeleton`
    The hover skeleton every hover-type problem subclasses: kinematics families, objective registry,
    lift = weight, starts, solves.
:mod:`~flapopt.design.declarations`
    The shared declarations: fixed-parameter ranges, default design bounds, flier and modes.
:mod:`~flapopt.design.hover`
    Hover at minimum power, kinematics and natural frequency together (Eq. 5.16–5.19).
:mod:`~flapopt.design.hover_search`
    Global search for the best stable hover optimum.
:mod:`~flapopt.design.phase_transition`
    Minimum-time stroke-deviation phase transitions (free final time).
"""
