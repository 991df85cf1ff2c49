"""The physics of one flapping wing, written once in CasADi operations (seed Ch. 2, 4, 5).

Modules follow the equations' pipeline and import only downwards; every module is placed in the
layers of ``pyproject.toml`` ("The physics pipeline"), and CI checks both the layers and that none
is left out. From the bottom:

:mod:`~flapopt.model.constants`
    g, the inertial up axis.
:mod:`~flapopt.model.kinematics`
    Euler rotation R, angular velocity Ω (Eq. 4.2–4.5, 2.1), angle profiles.
:mod:`~flapopt.model.wing`, :mod:`~flapopt.model.body`, :mod:`~flapopt.model.materials`, :mod:`~flapopt.model.actuator`
    Planforms, mass properties, modal data (Eq. 2.8–2.12); the flier's body; the materials table;
    linear and DC actuators as joint elements.
:mod:`~flapopt.model.aero`, :mod:`~flapopt.model.structure`
    Blade-element aerodynamics (Eq. 4.11–4.34); rigid inertia and the modal equations by
    Lagrange + AD (Eq. 4.7–4.10, 2.14, 5.1).
:mod:`~flapopt.model.strip_aero`
    Blade-element loads strip by strip, for a wing whose hinge moves.
:mod:`~flapopt.model.power`, :mod:`~flapopt.model.wing_definition`
    Aerodynamic, inertial and total power (Eq. 5.2–5.6); wings as built (planform, membrane,
    strut, clamp, point masses), their validation and canonical form.
:mod:`~flapopt.model.design_model`, :mod:`~flapopt.model.wing_file`
    The wing model with the structure as inputs; wing definition files (TOML).
:mod:`~flapopt.model.wing_model`, :mod:`~flapopt.model.free_flight`, :mod:`~flapopt.model.hinge`
    All of it as one CasADi Function at one instant (:class:`~flapopt.model.wing_model.WingModel`);
    the free-flying body with two wings; Euler angles solved for (passive pitch, driven roll).
:mod:`~flapopt.model.presets`
    The seed's insects (Tables 4.1, 4.2, 5.1), also as wing definition files.

Nothing here imports the OCP layer, the analyses or anything above them (checked in CI).
"""
