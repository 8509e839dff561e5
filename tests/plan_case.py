"""The paper's case as literal test data (copied from SEED.md, never computed by the code)."""

from __future__ import annotations

import numpy as np

WAYPOINTS_DEG = np.array(
    [
        [10, 55, 70, 125, 105, 95, -15, -55],
        [15, 20, 25, -50, -60, -75, -15, 5],
        [40, 175, 195, 115, 10, -15, 95, 45],
    ],
    dtype=float,
).T
VMAX = np.array([90.0, 85.0, 90.0])
AMAX = np.array([35.0, 30.0, 65.0])
JMAX = np.array([50.0, 50.0, 45.0])
T_STAR_SYNC = 17.5984
T_STAR_AXIS = (9.7527, 10.1113, 15.5465)
REVERSAL_BOUNDS = (8.16, 8.07, 11.18)  # "about", per SEED.md
