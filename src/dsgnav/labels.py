"""The one semantic label table of dsgnav: class names and their ids (id = index).

Ids 0..23 (`unknown`, 6 room classes, 17 object classes) are the `semantic class` node
feature of the graph observation (paper Sec. 3.2): a trained policy reads them, so they
never change and the table is append-only. The pixel classes `floor`, `ceiling` and
`wall` come after them; they only appear in the simulator's semantic image. Id 0,
`unknown`, is the class of every label a source gives that dsgnav does not know.

Everyone labels with these ids: the simulator's semantic image and ground-truth DSG
(whose labelspace names them, so consumers map by name), dsg_node's scene graph (a
source's own labels map to them through `dsg_node.labels.LabelMap`), the policies.
"""

from __future__ import annotations

UNKNOWN = "unknown"

ROOM_CLASSES: tuple[str, ...] = (
    "office",
    "conference_room",
    "hallway",
    "bathroom",
    "break_room",
    "storage_room",
)
TARGET_ROOM_CLASSES: tuple[str, ...] = ("office", "conference_room")
"""Rooms the task's targets are placed in (paper Sec. 4)."""
DISTRACTOR_ROOM_CLASSES: tuple[str, ...] = tuple(
    n for n in ROOM_CLASSES if n not in TARGET_ROOM_CLASSES
)

OBJECT_CLASSES: tuple[str, ...] = (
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
)

PIXEL_CLASSES: tuple[str, ...] = ("floor", "ceiling", "wall")
"""Surfaces of the semantic image that are no scene-graph node."""

# The label table: class id = index. Append only.
CLASS_NAMES: tuple[str, ...] = (UNKNOWN, *ROOM_CLASSES, *OBJECT_CLASSES, *PIXEL_CLASSES)
CLASS_IDS: dict[str, int] = {name: i for i, name in enumerate(CLASS_NAMES)}
UNKNOWN_ID = 0
ROOM_CLASS_IDS: tuple[int, ...] = tuple(CLASS_IDS[n] for n in ROOM_CLASSES)
OBJECT_CLASS_IDS: tuple[int, ...] = tuple(CLASS_IDS[n] for n in OBJECT_CLASSES)
TARGET_ROOM_CLASS_IDS: tuple[int, ...] = tuple(CLASS_IDS[n] for n in TARGET_ROOM_CLASSES)


def class_id(name: str) -> int:
    """The class id of one of our class names; `unknown` (0) for anything else."""
    return CLASS_IDS.get(name, UNKNOWN_ID)
