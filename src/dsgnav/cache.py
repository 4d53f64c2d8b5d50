"""A disk cache of built scenes, shared by every process of this checkout's code.

Building an office (layout, ESDF, places, ground-truth DSG, the observation's graph) takes
about 0.2 s of CPU, and PPO draws a new one of its 1,004 training offices every 1,600
steps of each environment: 11-15% of a GCN rollout's CPU went into rebuilding offices that
an earlier run, or another environment, had already built (README, "Configuration"). A
scene is a pure function of its name, the generator version and the code, so its pickle
is kept under `$DSGNAV_CACHE_DIR` (default `$XDG_CACHE_HOME/dsgnav`, else
`~/.cache/dsgnav`), in a folder named by a hash of the source of the packages that build
it (`dsgnav`, `sim_node`, `dsg_node`) and the versions of the libraries they call: an
edited generator never reads an old scene. About 3 MB per office; the folders of older
code are removed (the newest `KEEP_CODE_VERSIONS` stay). `DSGNAV_CACHE=off` builds
everything in memory only. A file that cannot be read is rebuilt; one that cannot be
written is skipped.

The files are pickles, so the folder is created private (0700): only its owner's
processes write what they read.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import importlib.util
import os
import pickle
import shutil
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from dsgnav.files import write_bytes_atomic

T = TypeVar("T")

CODE_PACKAGES = ("dsgnav", "sim_node", "dsg_node")
"""Packages whose source a cached scene depends on (any .py file in them counts)."""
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


@functools.lru_cache(maxsize=1)
def code_key() -> str:
    """sha256 of the building packages' source files and the libraries' versions."""
    h = hashlib.sha256(f"python {sys.version_info[:2]}".encode())
    for lib in LIBRARIES:
        try:
            h.update(f"{lib} {importlib.metadata.version(lib)}".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{lib} -".encode())
    for pkg in CODE_PACKAGES:
        spec = importlib.util.find_spec(pkg)
        roots = list(spec.submodule_search_locations or []) if spec else []
        for root in roots:
            for f in sorted(Path(root).rglob("*.py")):
                h.update(f"{pkg}/{f.relative_to(root)}".encode())
                h.update(f.read_bytes())
    return h.hexdigest()


def _code_folder(root: Path) -> Path:
    folder = root / code_key()[:16]
    if not folder.is_dir():
        root.mkdir(parents=True, exist_ok=True, mode=0o700)
        folder.mkdir(exist_ok=True, mode=0o700)
        _prune(root, keep=folder)
    return folder


def _prune(root: Path, keep: Path) -> None:
    """Remove the folders of all but the newest `KEEP_CODE_VERSIONS` code versions."""
    try:
        others = [d for d in root.iterdir() if d.is_dir() and d != keep and len(d.name) == 16]
        others.sort(key=lambda d: d.stat().st_mtime, reverse=True)
        for d in others[KEEP_CODE_VERSIONS - 1 :]:
            shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass


def disk_cached(
    kind: str, name: str, build: Callable[[], T], depends: tuple[str | Path, ...] = ()
) -> T:
    """`build()`'s value, from `<cache>/<code>/<kind>/<name>.pkl` when that exists (a
    pure `build` of this code and `name` only: the caller's promise). `depends`: source
    files outside `CODE_PACKAGES` that `build` runs (the caller's module), hashed into
    the folder name."""
    root = cache_dir()
    if root is None:
        return build()
    try:
        if depends:
            h = hashlib.sha256(b"".join(Path(f).read_bytes() for f in depends))
            kind = f"{kind}-{h.hexdigest()[:12]}"
        path = _code_folder(root) / kind / f"{name}.pkl"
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
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        write_bytes_atomic(path, pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
    except OSError as e:
        _warn_once(f"dsgnav: scene cache not written in {root} ({e}); DSGNAV_CACHE=off skips it")
    return value


_warned: list[str] = []


def _warn_once(message: str) -> None:
    if not _warned:
        _warned.append(message)
        warnings.warn(message, RuntimeWarning, stacklevel=3)
