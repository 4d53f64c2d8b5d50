"""What the simulator adds to the one label table (`dsgnav.labels`): pixel ids and colours.

The semantic image, the scene's objects and rooms and the ground-truth DSG all use the
table's class ids; `floor`, `ceiling` and `wall` are pixel classes only. `CLASS_COLORS[id]`
is the colour (RGB, 0-255) of each class in the RGB render and the plots, indexed like the
table; every class needs one (a class appended to the table without a colour fails here).
"""

from __future__ import annotations

import numpy as np

from dsgnav.labels import CLASS_IDS, CLASS_NAMES

FLOOR, CEILING, WALL = CLASS_IDS["floor"], CLASS_IDS["ceiling"], CLASS_IDS["wall"]

_COLORS: dict[str, tuple[int, int, int]] = {
    "unknown": (0, 0, 0),
    "floor": (150, 140, 125),
    "ceiling": (235, 235, 230),
    "wall": (205, 200, 190),
    "desk": (140, 95, 55),
    "chair": (40, 60, 150),
    "table": (170, 120, 70),
    "conference_table": (110, 70, 40),
    "cabinet": (120, 120, 130),
    "shelf": (150, 110, 80),
    "sofa": (160, 40, 50),
    "plant": (40, 150, 50),
    "whiteboard": (245, 245, 250),
    "printer": (60, 60, 60),
    "trash_can": (90, 90, 90),
    "refrigerator": (210, 215, 220),
    "counter": (185, 175, 160),
    "sink": (170, 200, 220),
    "toilet": (240, 240, 240),
    "coffee_table": (130, 90, 60),
    "box": (190, 150, 100),
    "office": (255, 214, 165),
    "conference_room": (255, 160, 120),
    "hallway": (205, 220, 235),
    "bathroom": (170, 225, 225),
    "break_room": (200, 235, 180),
    "storage_room": (215, 200, 225),
}
CLASS_COLORS = np.array([_COLORS[name] for name in CLASS_NAMES], dtype=np.uint8)
