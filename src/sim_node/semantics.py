"""Semantic classes of the office world: one id space for image pixels and DSG labels.

Ids are indices into `CLASS_NAMES`. Pixel classes `floor`, `ceiling` and `wall` only
appear in the semantic image; object classes label DSG layer-2 nodes, room classes
label DSG layer-4 nodes. The graph's labelspace metadata carries the same id -> name
map, so consumers map labels by name (`unknown` for anything else).

Colour map (RGB, 0-255) used by the RGB render and the plots: `CLASS_COLORS[id]`.
"""

from __future__ import annotations

import numpy as np

CLASS_NAMES: tuple[str, ...] = (
    "unknown",
    "floor",
    "ceiling",
    "wall",
    # objects (DSG layer 2)
    "desk",
    "chair",
    "table",
    "conference_table",
    "cabinet",
    "shelf",
    "sofa",
    "plant",
    "whiteboard",
    "printer",
    "trash_can",
    "refrigerator",
    "counter",
    "sink",
    "toilet",
    "coffee_table",
    "box",
    # rooms (DSG layer 4)
    "office",
    "conference_room",
    "hallway",
    "bathroom",
    "break_room",
    "storage_room",
)
CLASS_ID: dict[str, int] = {n: i for i, n in enumerate(CLASS_NAMES)}

OBJECT_CLASSES: tuple[str, ...] = CLASS_NAMES[4:21]
ROOM_CLASSES: tuple[str, ...] = CLASS_NAMES[21:]
TARGET_ROOM_CLASSES: tuple[str, ...] = ("office", "conference_room")
DISTRACTOR_ROOM_CLASSES: tuple[str, ...] = ("hallway", "bathroom", "break_room", "storage_room")

UNKNOWN, FLOOR, CEILING, WALL = 0, 1, 2, 3

CLASS_COLORS = np.array(
    [
        (0, 0, 0),  # unknown
        (150, 140, 125),  # floor
        (235, 235, 230),  # ceiling
        (205, 200, 190),  # wall
        (140, 95, 55),  # desk
        (40, 60, 150),  # chair
        (170, 120, 70),  # table
        (110, 70, 40),  # conference_table
        (120, 120, 130),  # cabinet
        (150, 110, 80),  # shelf
        (160, 40, 50),  # sofa
        (40, 150, 50),  # plant
        (245, 245, 250),  # whiteboard
        (60, 60, 60),  # printer
        (90, 90, 90),  # trash_can
        (210, 215, 220),  # refrigerator
        (185, 175, 160),  # counter
        (170, 200, 220),  # sink
        (240, 240, 240),  # toilet
        (130, 90, 60),  # coffee_table
        (190, 150, 100),  # box
        (255, 214, 165),  # office
        (255, 160, 120),  # conference_room
        (205, 220, 235),  # hallway
        (170, 225, 225),  # bathroom
        (200, 235, 180),  # break_room
        (215, 200, 225),  # storage_room
    ],
    dtype=np.uint8,
)


def class_name(label: int) -> str:
    """Name of a class id; `unknown` for ids outside the table."""
    return CLASS_NAMES[label] if 0 <= label < len(CLASS_NAMES) else "unknown"
