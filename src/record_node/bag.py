"""A rosbag2 bag on disk (Jazzy layout): the directory, its metadata.yaml and its .mcap.

A bag is a directory holding `metadata.yaml` and one `<name>_0.mcap`, laid out as Jazzy's
`ros2 bag record -s mcap` writes it. The rest of the recording layer builds on this one:
`definitions` (what a channel declares about its topic), `writer` (BagWriter), `reader`
(raw and decoded messages, topics), `episodes` (a recording grouped for offline
learning), `info` (`dsgnav bag info`), `recover` (a killed recording completed). None of
them imports rclpy; every one raises `BagError` for a bag it cannot use.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import yaml

METADATA_FILE = "metadata.yaml"


class BagError(ValueError):
    """Not a readable bag: the message is one line naming the path and the problem."""


def default_bag_name() -> str:
    """rosbag2's default name: rosbag2_YYYY_MM_DD-HH_MM_SS."""
    return time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


def write_metadata_yaml(path: Path, info: dict[str, Any]) -> None:
    """metadata.yaml, written atomically (a reader never sees half a file)."""
    tmp = path / (METADATA_FILE + ".tmp")
    tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False))
    tmp.replace(path / METADATA_FILE)


def mcap_path(path: str | Path) -> Path:
    """The .mcap file of a bag directory (or the file itself); BagError if there is none."""
    p = Path(path)
    if p.is_file():
        if p.suffix != ".mcap":
            raise BagError(f"{p}: not a bag (expected a rosbag2 directory or an .mcap file)")
        return p
    if not p.is_dir():
        raise BagError(f"{p}: no such bag")
    meta = p / METADATA_FILE
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            rel = info["relative_file_paths"]
            if not isinstance(rel, list) or not rel or not isinstance(rel[0], str):
                raise TypeError("relative_file_paths is not a list of file names")
        except (yaml.YAMLError, KeyError, TypeError, IndexError, UnicodeDecodeError) as e:
            raise BagError(f"{meta}: not a rosbag2 metadata file ({type(e).__name__})") from e
        except OSError as e:
            raise BagError(f"{meta}: unreadable ({e.strerror})") from e
        if info.get("storage_identifier") != "mcap":
            raise BagError(f"{p}: storage {info.get('storage_identifier')!r} is not mcap")
        f = p / rel[0]
        if not f.is_file():
            raise BagError(f"{p}: {rel[0]} listed in metadata.yaml is missing")
        return f
    files = sorted(p.glob("*.mcap"))
    if not files:
        raise BagError(f"{p}: not a bag (no metadata.yaml, no .mcap file)")
    raise BagError(
        f"{p}: no metadata.yaml (recorder killed?); run `dsgnav bag recover {p}` to complete it"
    )
