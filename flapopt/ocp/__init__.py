"""Optimal-control problems by name, their collocation transcription and their solutions.

This layer knows no physics (checked in CI): it imports nothing from :mod:`flapopt.model`
or above.
"""
