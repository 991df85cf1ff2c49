"""Physical constants and the frame convention every layer shares.

``UP_INERTIAL`` is "up" in the wing's inertial frame XYZ: the seed's X axis points down in
hover (Fig. 4.1, §4.2.2), so up is −X (decision and reason in ``docs/conventions.md``).
"""

import numpy as np

G = 9.81
"""Gravitational acceleration (m/s²)."""

UP_INERTIAL = np.array([-1.0, 0.0, 0.0])
"""Unit vector "up" in the wing's inertial frame XYZ."""
