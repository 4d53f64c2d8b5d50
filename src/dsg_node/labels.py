"""The one semantic label table of dsgnav, and label maps from a source's labels to it.

Our class ids are the `semantic class` node feature (paper Sec. 3.2), so they must not
change between training and deployment: the table below is append-only. Id 0 is
`unknown`, the explicit class of every label a source gives that the map does not know.

A source (the simulator, a real Hydra) names its labels either by integer id or, when its
graph carries labelspace metadata, by name. A `LabelMap` turns either into our class id:
by default a source name equal to one of ours maps to it; a YAML file can add aliases:

    names: {couch: sofa, bin: trash_can}   # source labelspace name -> our name
    ids: {5: chair, 12: desk}              # source label id -> our name (wins over names)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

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

# The label table: class id = index. Append only.
CLASS_NAMES: tuple[str, ...] = (UNKNOWN, *ROOM_CLASSES, *OBJECT_CLASSES)
CLASS_IDS: dict[str, int] = {name: i for i, name in enumerate(CLASS_NAMES)}
UNKNOWN_ID = 0
ROOM_CLASS_IDS: tuple[int, ...] = tuple(CLASS_IDS[n] for n in ROOM_CLASSES)
OBJECT_CLASS_IDS: tuple[int, ...] = tuple(CLASS_IDS[n] for n in OBJECT_CLASSES)


def class_id(name: str) -> int:
    """Our class id for one of our class names; `unknown` (0) for anything else."""
    return CLASS_IDS.get(name, UNKNOWN_ID)


@dataclass
class LabelMap:
    """Source labels (ids or labelspace names) -> our class ids."""

    names: dict[str, str] = field(default_factory=dict)
    """Source labelspace name -> our class name (aliases; our own names map to themselves)."""
    ids: dict[int, str] = field(default_factory=dict)
    """Source integer label -> our class name; consulted before the labelspace name."""

    def __post_init__(self) -> None:
        for src, ours in [*self.names.items(), *self.ids.items()]:
            if ours not in CLASS_IDS:
                raise ValueError(f"label map: {src!r} -> {ours!r} is not a dsgnav class name")

    @classmethod
    def load(cls, path: str | Path) -> LabelMap:
        """Read a YAML label map (keys `names` and/or `ids`)."""
        data = yaml.safe_load(Path(path).read_text()) or {}
        unknown = set(data) - {"names", "ids"}
        if unknown:
            raise ValueError(f"label map {path}: unknown key {sorted(unknown)[0]!r}")
        names = {str(k): str(v) for k, v in (data.get("names") or {}).items()}
        ids = {int(k): str(v) for k, v in (data.get("ids") or {}).items()}
        return cls(names=names, ids=ids)

    def lookup(self, label: int, name: str | None) -> int:
        """Our class id for a source label id and its labelspace name (None if it has none)."""
        if label in self.ids:
            return CLASS_IDS[self.ids[label]]
        if name is not None:
            key = name.strip()
            if key in self.names:
                return CLASS_IDS[self.names[key]]
            return class_id(key.lower().replace(" ", "_"))
        return UNKNOWN_ID
