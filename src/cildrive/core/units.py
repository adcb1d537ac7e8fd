"""Units and the vehicle's constants that more than one layer needs.

Full lock is the one constant that ties the vehicle model, the expert's labels, the
dataset's normalised steering and the policy's steering classes together: it is defined
here once and everything else derives from it.
"""

from __future__ import annotations

import math

KMH = 1.0 / 3.6  # [m/s] per [km/h]

FULL_LOCK_WHEEL_DEG = 540.0  # [deg] the steering wheel's full lock, either way (the paper)
FULL_LOCK_WHEEL_RAD = math.radians(FULL_LOCK_WHEEL_DEG)  # [rad]
