"""The paper's discrete action space: move forward 0.5 m, turn left or right 8 degrees."""

from __future__ import annotations

import math
from enum import IntEnum


class Action(IntEnum):
    FORWARD = 0
    TURN_LEFT = 1
    TURN_RIGHT = 2


FORWARD_M = 0.5
TURN_RAD = math.radians(8)
NUM_ACTIONS = 3
