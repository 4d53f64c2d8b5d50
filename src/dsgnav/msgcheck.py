"""Refuse to run with missing or stale ROS message packages, with one clear line.

`scripts/setup` builds `msgs/` into the venv and writes a stamp: the SHA-256 of every
file under `msgs/`. If the interface packages cannot be imported, or the `msgs/` tree of
this checkout no longer matches the stamp (edited and not rebuilt), every entry point
prints one line saying to run `scripts/setup` and exits with status 3.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

EXIT_MESSAGES = 3
STAMP_NAME = "dsgnav_msgs.sha256"
INTERFACE_MODULES = ("dsgnav_msgs.msg", "dsgnav_msgs.srv", "hydra_msgs.msg")


def repo_root() -> Path | None:
    """The checkout this package runs from (editable install), or None when installed."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "msgs").is_dir() and (root / "pyproject.toml").is_file() else None


def msgs_dir() -> Path | None:
    override = os.environ.get("DSGNAV_MSGS_DIR")
    if override:
        return Path(override)
    root = repo_root()
    return root / "msgs" if root else None


def tree_hash(path: Path) -> str:
    """SHA-256 over the relative paths and contents of the interface sources."""
    h = hashlib.sha256()
    for f in sorted(path.rglob("*")):
        if f.is_file() and f.suffix in {".msg", ".srv", ".xml", ".txt", ".action"}:
            h.update(str(f.relative_to(path)).encode())
            h.update(b"\0")
            h.update(f.read_bytes())
    return h.hexdigest()


def stamp_path() -> Path:
    return Path(sys.prefix) / "share" / "dsgnav" / STAMP_NAME


def problem() -> str | None:
    """What is wrong with the message packages, or None when they are usable."""
    import importlib

    for mod in INTERFACE_MODULES:
        try:
            importlib.import_module(mod)  # layers: external only (ROS message packages)
        except ImportError:
            return f"ROS message package '{mod.split('.')[0]}' is not built"
    src = msgs_dir()
    if src is None or not src.is_dir():
        return None  # installed without sources: nothing to compare against
    stamp = stamp_path()
    if not stamp.is_file():
        return "ROS message packages have no build stamp"
    if stamp.read_text().strip() != tree_hash(src):
        return f"ROS message packages are older than {src} (edited, not rebuilt)"
    return None


def ensure_messages(prog: str) -> None:
    """Exit with one line when the message packages are missing or stale."""
    why = problem()
    if why:
        print(f"{prog}: {why}; run scripts/setup", file=sys.stderr)
        raise SystemExit(EXIT_MESSAGES)
