"""Body-frame quantities of an attitude quaternion, for one sample (plain floats).

The live chassis node gets the attitude as the odometry's quaternion (x, y, z, w), body to ENU; the
chassis model takes the world's up direction in body axes; the world roll and pitch are what the
chassis state's roll and pitch relative to the road differ from on a banked road. scipy's ``Rotation``
gives the same (``test_chassis_wheel`` pins them) but costs ~20 us per call at 1 kHz.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def up_in_body(q: Sequence[float]) -> tuple[float, float, float]:
    """World up (ENU z) in body axes: the third row of the body-to-ENU rotation of the unit quaternion
    ``q`` (x, y, z, w), ``R[2, :] = (2 (x z - w y), 2 (y z + w x), 1 - 2 (x^2 + y^2))``."""
    x, y, z, w = q
    return 2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)


def roll_pitch(q: Sequence[float]) -> tuple[float, float]:
    """(roll, pitch), rad, of the unit quaternion ``q`` (x, y, z, w): the intrinsic Z-Y'-X'' angles
    (``Rotation.from_quat(q).as_euler("ZYX")[2], [1]``), ``atan2(2 (w x + y z), 1 - 2 (x^2 + y^2))`` and
    ``asin(2 (w y - z x))`` (clipped to [-1, 1] against rounding)."""
    x, y, z, w = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch
