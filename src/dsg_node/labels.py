"""Label maps: a source's semantic labels -> dsgnav's class ids (`dsgnav.labels`).

Our class ids are the `semantic class` node feature (paper Sec. 3.2), the same in
training and deployment whatever the source; the one table is `dsgnav.labels`. Every
label a source gives that the map does not know becomes `unknown` (0).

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

from dsgnav.labels import CLASS_IDS, UNKNOWN_ID, class_id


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
