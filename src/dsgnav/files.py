"""Files written atomically get the mode every other output gets.

`tempfile.mkstemp` creates its file 0600 (it is meant for secrets); renamed into place, a
checkpoint or dataset would then be readable by its owner only, unlike every other file
dsgnav writes (0666 less the umask). `give_umask_mode` puts the usual mode back before
the rename.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any


def current_umask() -> int:
    """This process's umask (read from /proc, so no thread ever sees it changed)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def give_umask_mode(path: str | Path) -> None:
    """chmod `path` to 0666 less the umask: the mode `open(path, "w")` would have given."""
    os.chmod(path, 0o666 & ~current_umask())


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write `path` by temp file + rename, with the usual mode: a reader (or a crash)
    never leaves half a file."""
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        give_umask_mode(tmp)  # mkstemp made it 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: str | Path, obj: Any) -> None:
    """`obj` as JSON (indent 1) by `write_bytes_atomic`: a reader sees the old file or the
    new one, never half."""
    write_bytes_atomic(path, json.dumps(obj, indent=1).encode())


def read_json(path: str | Path) -> Any:
    """The JSON in `path`; None when it is missing or not (yet, or no longer) JSON."""
    try:
        return json.loads(Path(path).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
