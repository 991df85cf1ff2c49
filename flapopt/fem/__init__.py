"""Plate finite elements for wing modes (scikit-fem) and import of external FE results.

:mod:`~flapopt.fem.mesh`
    Planform meshes.
:mod:`~flapopt.fem.plate`
    Kirchhoff plate modes (Argyris / Morley), mass-normalised, with a_k and strains.
:mod:`~flapopt.fem.io`
    ABAQUS text, CSV and NPZ import of modal results.
:mod:`~flapopt.fem.wing_modes`
    Modes of a wing definition: membrane plate + leading-edge strut (beam) + point masses.
:mod:`~flapopt.fem.design_map`
    The modal data as a CasADi Function of the structural design variables.
:mod:`~flapopt.fem.strut_study`
    Which leading-edge strut gives a target fundamental frequency, at what mass.
"""
