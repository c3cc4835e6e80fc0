"""ESTIMATOR_STATUS: what the estimate provides (ESTIMATOR_STATUS_FLAGS) and its test ratios.

With the EKF (``[autopilot] estimator = "ekf"``, sitl/autopilot/ekf.py) the flags, innovation test
ratios and accuracies are the filter's (``Estimate.status_flags`` etc.). The truth pass-through
(sitl/autopilot/estimator.py) has no innovations: test ratios 0, the accuracies the GPS's eph/epv.
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

NAME = "ESTIMATOR_STATUS"
MSG_ID = 230
DEFAULT_RATE_HZ = 0.5  # PX4 v1.16 mavlink_main.cpp, MAVLINK_MODE_NORMAL
VALID_FLAGS = (
    mavlink2.ESTIMATOR_ATTITUDE
    | mavlink2.ESTIMATOR_VELOCITY_HORIZ
    | mavlink2.ESTIMATOR_VELOCITY_VERT
    | mavlink2.ESTIMATOR_POS_HORIZ_REL
    | mavlink2.ESTIMATOR_POS_HORIZ_ABS
    | mavlink2.ESTIMATOR_POS_VERT_ABS
    | mavlink2.ESTIMATOR_PRED_POS_HORIZ_REL
    | mavlink2.ESTIMATOR_PRED_POS_HORIZ_ABS
)


def build(t: Any) -> Any:
    valid = getattr(t.est, "valid", False)
    g = t.hil_gps
    eph = g.eph * 0.01 if g is not None and g.eph != 65535 else 0.0
    epv = g.epv * 0.01 if g is not None and g.epv != 65535 else 0.0
    flags = VALID_FLAGS if valid else mavlink2.ESTIMATOR_UNINITIALIZED
    reported = getattr(t.est, "status_flags", -1)
    if not valid or reported < 0:
        return mavlink2.MAVLink_estimator_status_message(
            t.time_us, flags, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, eph, epv
        )
    e = t.est
    vel, pos, hgt, mag = e.test_ratios
    h_acc = e.pos_horiz_accuracy_m if math.isfinite(e.pos_horiz_accuracy_m) else eph
    v_acc = e.pos_vert_accuracy_m if math.isfinite(e.pos_vert_accuracy_m) else epv
    return mavlink2.MAVLink_estimator_status_message(
        t.time_us, reported or mavlink2.ESTIMATOR_UNINITIALIZED, vel, pos, hgt, mag, 0.0, 0.0, h_acc, v_acc
    )
