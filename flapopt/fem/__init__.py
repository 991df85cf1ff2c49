"""Plate finite elements for wing modes (scikit-fem) and import of external FE results.

:mod:`~flapopt.fem.mesh`
    Planform meshes.
:mod:`~flapopt.fem.plate`
    Kirchhoff plate modes (Argyris / Morley), mass-normalised, with a_k and strains.
:mod:`~flapopt.fem.io`
    ABAQUS text, CSV and NPZ import of modal results.
"""
