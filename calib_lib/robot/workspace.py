"""Where measurement poses lie: a cylinder sector around the base axis, and the IK seed."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: a typical UR tool-down configuration (elbow up, wrist 2 at +pi/2), the IK seed (rad)
HOME_Q = np.array([-math.pi / 2, -math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, 0.0])


@dataclass(frozen=True)
class Region:
    """A cylinder sector around the base axis: radius and height (m), azimuth (rad)."""

    radius: tuple[float, float] = (0.35, 0.65)
    height: tuple[float, float] = (0.10, 0.50)
    azimuth_centre: float = -math.pi / 2
    azimuth_half_width: float = math.radians(60)


DEFAULT_REGION = Region()
