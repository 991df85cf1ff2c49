"""Optimal-control problems by name, their collocation transcription and their solutions.

:class:`OCP`
    Declaration by name: states, controls, static variables, fixed parameters, horizon,
    dynamics, integrals, objective terms, constraints, outputs (:mod:`.problem`).
:class:`Collocation`
    The NLP of an OCP by orthogonal collocation, built once, solved many times (:mod:`.transcription`).
:class:`~flapopt.ocp.layout.Layout`
    Where every variable and constraint row of a collocation NLP sits; everything that needs a
    position asks it (:mod:`.layout`).
:class:`CollocationScheme`
    Radau / Gauss collocation matrices in a stable basis (:mod:`.schemes`).
:class:`Solution`
    The one result type: values by name, status, stability, active bounds, checks, JSON (:mod:`.solution`).
:func:`continuation`, :func:`sweep`, :func:`epsilon_constraint`
    Warm-started branches and Pareto fronts (:mod:`.continuation`).

This layer knows no physics (checked in CI): it imports nothing from :mod:`flapopt.model`
or above.
"""

from flapopt.ocp.continuation import continuation, epsilon_constraint, sweep
from flapopt.ocp.problem import OCP
from flapopt.ocp.schemes import CollocationScheme
from flapopt.ocp.solution import Solution
from flapopt.ocp.transcription import Collocation

__all__ = ["OCP", "Collocation", "CollocationScheme", "Solution", "continuation", "sweep", "epsilon_constraint"]
