"""Every figure flapopt draws (matplotlib, Agg backend); nothing below this package plots.

:mod:`~flapopt.plotting.hover`
    Hover optimum figures (Fig. 5.4–5.6) and trajectories.
:mod:`~flapopt.plotting.batch`
    Plots of batch stores and trade results.
:mod:`~flapopt.plotting.studies`
    Figures of the seed reproductions.
"""
