"""Unit conversions used in more than one place (SI inside; these convert at the edges)."""

from __future__ import annotations

import math

RPM_PER_RAD_S = 60.0 / (2.0 * math.pi)  # [rpm] per [rad/s]: revolutions per minute of an angular speed
