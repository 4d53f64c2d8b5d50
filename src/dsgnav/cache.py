"""A disk cache of built scenes, shared by every process of this checkout's code.

Building an office (layout, ESDF, places, ground-truth DSG, the observation's graph) takes
about 0.2 s of CPU, and PPO draws a new one of its 1,004 training offices every 1,600
steps of each environment: 11-15% of a GCN rollout's CPU went into rebuilding offices that
an earlier run, or another environment, had already built (README, "Configuration"). A
scene is a pure function of its name, the generator version and the code, so its pickle
is kept under `$DSGNAV_CACHE_DIR` (default `$XDG_CACHE_HOME/dsgnav`, else
`~/.cache/dsgnav`) in a folder named by a hash of the source its caller names (the
packages that build it: `sim_node` and `dsgnav` for a scene) and of the versions of the
libraries they call: an edited generator never reads an old scene. About 3 MB per office;
of each kind, the folders of all but the newest `KEEP_CODE_VERSIONS` code versions are
removed. `DSGNAV_CACHE=off` builds everything in memory only. A file that cannot be read
is rebuilt; one that cannot be written is skipped (one warning).

The files are pickles, so the cache folder is made private (0700): only its owner's
processes write what they read.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import os
import pickle
import shutil
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import TypeVar

from dsgnav.files import write_bytes_atomic

T = TypeVar("T")

Code = ModuleType | str | Path
"""What a cached value's build runs: a package (every .py file under it), a module or a
source file."""
LIBRARIES = ("numpy", "scipy", "spark-dsg", "numba")
KEEP_CODE_VERSIONS = 3


def cache_dir() -> Path | None:
    """The cache root, or None when `DSGNAV_CACHE=off`."""
    if os.environ.get("DSGNAV_CACHE", "").lower() in ("off", "0", "false", "no"):
        return None
    if os.environ.get("DSGNAV_CACHE_DIR"):
        return Path(os.environ["DSGNAV_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "dsgnav"


def _sources(code: tuple[Code, ...]) -> tuple[str, ...]:
    """The folders (of packages) and files (of modules) of `code`."""
    out = []
    for c in code:
        if isinstance(c, ModuleType):
            out += list(getattr(c, "__path__", [])) or [str(c.__file__)]
        else:
            out.append(str(c))
    return tuple(out)


@functools.lru_cache(maxsize=16)
def code_key(sources: tuple[str, ...]) -> str:
    """sha256 of the source files under `sources` (folders, recursively, or files) and
    of the libraries' versions."""
    h = hashlib.sha256(f"python {sys.version_info[:2]}".encode())
    for lib in LIBRARIES:
        try:
            h.update(f"{lib} {importlib.metadata.version(lib)}".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{lib} -".encode())
    for src in sources:
        root = Path(src)
        files = sorted(root.rglob("*.py")) if root.is_dir() else [root]
        for f in files:
            h.update(f"{root.name}/{f.relative_to(root) if root.is_dir() else ''}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()


def _code_folder(root: Path, kind: str, key: str) -> Path:
    folder = root / kind / key[:16]
    if not folder.is_dir():
        (root / kind).mkdir(parents=True, exist_ok=True, mode=0o700)
        folder.mkdir(exist_ok=True, mode=0o700)
        _prune(root / kind, keep=folder)
    return folder


def _prune(kind_dir: Path, keep: Path) -> None:
    """Remove the folders of all but the newest `KEEP_CODE_VERSIONS` code versions."""
    try:
        others = [d for d in kind_dir.iterdir() if d.is_dir() and d != keep]
        others.sort(key=lambda d: d.stat().st_mtime, reverse=True)
        for d in others[KEEP_CODE_VERSIONS - 1 :]:
            shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass


def disk_cached(kind: str, name: str, build: Callable[[], T], code: tuple[Code, ...]) -> T:
    """`build()`'s value, from `<cache>/<kind>/<code hash>/<name>.pkl` when that exists.
    The caller's promise: `build` is a pure function of `name` and of the source in
    `code` (the packages and files it runs)."""
    root = cache_dir()
    if root is None:
        return build()
    try:
        path = _code_folder(root, kind, code_key(_sources(code))) / f"{name}.pkl"
    except OSError as e:
        _warn_once(f"dsgnav: no scene cache in {root} ({e}); DSGNAV_CACHE=off skips it")
        return build()
    if path.is_file():
        try:
            with path.open("rb") as f:
                return pickle.load(f)
        except Exception:  # noqa: BLE001 - a torn or foreign file: build it again
            pass
    value = build()
    try:
        write_bytes_atomic(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
    except OSError as e:
        _warn_once(f"dsgnav: scene cache not written in {root} ({e}); DSGNAV_CACHE=off skips it")
    return value


_warned: list[str] = []


def _warn_once(message: str) -> None:
    if not _warned:
        _warned.append(message)
        warnings.warn(message, RuntimeWarning, stacklevel=3)
