"""Analyses of the model in the time domain (no optimisation).

:mod:`~flapopt.analysis.simulate`
    CVODES integration, periodic steady state, Floquet multipliers.
:mod:`~flapopt.analysis.wingbeat`
    One evaluated wingbeat and its summary.
:mod:`~flapopt.analysis.steering`
    Stroke-deviation steering: order decomposition, two-wing body model (Ch. 4).
:mod:`~flapopt.analysis.transients`
    Transitions between steady wingbeats (Ch. 4).
"""
