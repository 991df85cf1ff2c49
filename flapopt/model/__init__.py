"""The physics of one flapping wing, written once in CasADi operations (seed Ch. 2, 4, 5).

Modules follow the equations' pipeline and import only downwards:

:mod:`~flapopt.model.constants`
    g, the inertial up axis.
:mod:`~flapopt.model.kinematics`
    Euler rotation R, angular velocity Ω (Eq. 4.2–4.5, 2.1), angle profiles.
:mod:`~flapopt.model.wing`
    Planforms, mass properties, modal data (Eq. 2.8–2.12).
:mod:`~flapopt.model.aero`
    Blade-element aerodynamics (Eq. 4.11–4.34).
:mod:`~flapopt.model.structure`
    Rigid inertia and the modal equations by Lagrange + AD (Eq. 4.7–4.10, 2.14, 5.1).
:mod:`~flapopt.model.power`
    Aerodynamic, inertial and total power (Eq. 5.2–5.6).
:mod:`~flapopt.model.wing_model`
    All of it as one CasADi Function at one instant (:class:`~flapopt.model.wing_model.WingModel`).
:mod:`~flapopt.model.presets`
    The seed's insects (Tables 4.1, 4.2, 5.1), also as wing definition files.
:mod:`~flapopt.model.materials`, :mod:`~flapopt.model.wing_definition`, :mod:`~flapopt.model.wing_file`
    Wings as built: the materials table, wing definitions and their TOML files.

Nothing here imports the OCP layer, the analyses or anything above them (checked in CI).
"""
