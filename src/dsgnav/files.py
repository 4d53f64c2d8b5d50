"""The files dsgnav writes: atomically, with the usual mode, at paths checked first.

`tempfile.mkstemp` creates its file 0600 (it is meant for secrets); renamed into place, a
checkpoint or dataset would then be readable by its owner only, unlike every other file
dsgnav writes (0666 less the umask). `give_umask_mode` puts the usual mode back before
the rename.

Every output path of every command goes through one rule (`check_output_file`,
`check_output_dir`, `claim_dir`, `create_new_dir`, below): checked before any work starts,
never one of the command's inputs; a report or figure replaces a file atomically; a run
folder or bag directory is claimed atomically, so two commands never both write one.
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
from collections.abc import Iterable, Iterator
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


# ---- output paths: one rule for every command -------------------------------------------------
#
# Every path a command writes (`--out`, `--json`, `--record`, an export) is checked before
# any work starts: the right kind, writable, and not one of the command's own inputs
# (which are never written). A report or figure may replace an existing file, atomically
# (`write_bytes_atomic`, `replacing`). A run folder is claimed by `claim_dir`, a bag
# directory by `create_new_dir`: either way two commands can never both write one.


class OutputPathError(ValueError):
    """An output path a command cannot or must not write: one line naming the flag and
    the fix (the command line prints it as its usage error)."""


def _nearest_existing(path: Path) -> Path:
    """`path` or its closest ancestor that exists (the directory a create would go into)."""
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _writable_dir(where: Path, path: Path, what: str) -> None:
    """Directory `where` (or the ancestor it would be made in) takes new files, proved by
    a probe file: `os.access` says yes to root everywhere, and a read-only mount says no
    only here. The message names `path`, the output."""
    import tempfile

    anc = _nearest_existing(where)
    if not anc.is_dir():
        raise OutputPathError(f"{what}: cannot write {path}: {anc} is a file, not a directory")
    try:
        fd, probe = tempfile.mkstemp(dir=anc, prefix=".dsgnav-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputPathError(
            f"{what}: cannot write {path}: {anc} is not writable ({e.strerror or e}); "
            "choose another path"
        ) from e


def _inside(path: Path, other: Path) -> bool:
    """`path` is `other` or lies inside it (symlinks resolved; hard links of one file too)."""
    a, b = path.resolve(), other.resolve()
    if a == b or b in a.parents:
        return True
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _refuse_inputs(path: Path, inputs: Iterable[str | Path], what: str) -> None:
    for inp in inputs:
        inp = Path(inp)
        if not inp.exists():
            continue  # not a file (a policy name, a preset): nothing to protect
        if _inside(path, inp):
            where = "is" if path.resolve() == inp.resolve() or inp.is_file() else "is inside"
            raise OutputPathError(
                f"{what}: {path} {where} {inp}, an input of this command (inputs are never "
                "written); choose a path outside it"
            )


def check_output_file(
    path: str | Path, inputs: Iterable[str | Path] = (), what: str = "--out"
) -> Path:
    """`path` as a file the command may write (a report, a figure, a dataset), checked
    before any work: not a directory, its parents creatable and writable, not one of
    `inputs` nor inside an input directory (a bag). An existing file may be replaced
    (atomically, by the writer). OutputPathError (one line) otherwise."""
    p = Path(path)
    if p.is_dir():
        raise OutputPathError(f"{what}: {path} is a directory; give a file name")
    if p.exists() and not p.is_file():
        raise OutputPathError(f"{what}: {path} is not a regular file; give a file name")
    _refuse_inputs(p, inputs, what)
    _writable_dir(p.parent, p, what)
    return p


def check_output_dir(
    path: str | Path, inputs: Iterable[str | Path] = (), what: str = "--out", new: bool = False
) -> Path:
    """`path` as a directory the command may write into (a run folder, an export, a bag
    when `new`: it must not exist yet), checked before any work: not a file, creatable and
    writable, not one of `inputs` nor inside an input directory. OutputPathError otherwise."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{what}: {path} is a file, not a directory")
    if new and p.exists():
        raise OutputPathError(f"{what}: {path} exists (one per run; choose a new path)")
    _refuse_inputs(p, inputs, what)
    _writable_dir(p, p, what)
    return p


def _make_dir(path: Path, what: str) -> tuple[bool, tuple[Path, ...]]:
    """Make `path` exclusively (`os.mkdir`: exactly one caller gets True), its missing
    parents first; returns (made it, the parents made)."""
    missing = [d for d in reversed(path.absolute().parents) if not d.exists()]
    made: list[Path] = []
    try:
        for d in missing:
            try:
                os.mkdir(d)
                made.append(d)
            except FileExistsError:
                pass
        os.mkdir(path)
        return True, tuple(made)
    except FileExistsError:
        return False, tuple(made)
    except OSError as e:
        raise OutputPathError(f"{what}: cannot create {path} ({e.strerror or e})") from e


def create_new_dir(path: str | Path, what: str = "--record") -> Path:
    """Create a directory that must be new (a bag: one per run) by an exclusive `mkdir`:
    of two commands given the same path, exactly one gets it; the other OutputPathError."""
    p = Path(path)
    made, _ = _make_dir(p, what)
    if not made:
        raise OutputPathError(f"{what}: {path} already exists (one per run; choose a new path)")
    return p


CLAIM_LOCK = ".dsgnav-claim"  # the lock file where a directory itself cannot be locked


class DirClaim:
    """A run folder held by this process: an exclusive `fcntl.flock` on the directory
    itself, for the claim's life (released by `release()`, or by the kernel when the
    process exits however it exits, so a killed run leaves no stale claim). Nothing is
    written into the directory for it (on a filesystem that cannot lock a directory,
    the hidden file `.dsgnav-claim` is locked instead, and kept).

    The directory is the run's own and stays; `track` names what a start is about to
    write, `commit` says the start succeeded, and `rollback` after a failed start
    removes what it created (the directory too when the claim made it and it is empty
    again) and puts back what it replaced. A rollback after a commit, or with nothing
    tracked, touches no file."""

    def __init__(self, path: Path, fd: int, created: bool, parents: tuple[Path, ...]) -> None:
        self.path = path
        self.fd = fd
        self.created = created  # this claim made the directory
        self._parents = parents  # ... and these missing parents
        self._before: dict[str, bytes | set[str] | None] = {}

    def track(self, *names: str) -> None:
        """Remember entries of the directory (files, or folders such as tb/) as they are
        now, before a start writes them."""
        for name in names:
            p = self.path / name
            if p.is_dir():
                self._before[name] = {str(q.relative_to(p)) for q in p.rglob("*")}
            elif p.is_file():
                self._before[name] = p.read_bytes()
            else:
                self._before[name] = None

    def commit(self) -> None:
        """The start succeeded (a first update, a checkpoint): what it wrote is the run's,
        and a later `rollback` only removes the directory if the claim made it and it
        is empty."""
        self._before.clear()

    def rollback(self) -> None:
        """Undo a failed start: what it created goes, what it replaced comes back; the
        directory and its parents go too if the claim made them and they are empty."""
        import shutil

        for name, before in self._before.items():
            p = self.path / name
            if before is None:
                if p.is_dir():
                    shutil.rmtree(p, ignore_errors=True)
                else:
                    p.unlink(missing_ok=True)
            elif isinstance(before, bytes):
                write_bytes_atomic(p, before)
            elif p.is_dir():  # a folder that was there: only the entries it gained go
                for q in sorted(p.rglob("*"), key=lambda q: -len(q.parts)):
                    if str(q.relative_to(p)) not in before:
                        shutil.rmtree(q) if q.is_dir() else q.unlink(missing_ok=True)
        self._before.clear()
        if self.created:
            if self.fd >= 0 and not stat.S_ISDIR(os.fstat(self.fd).st_mode):
                (self.path / CLAIM_LOCK).unlink(missing_ok=True)  # our lock file, in our folder
            for d in (self.path, *reversed(self._parents)):
                try:
                    d.rmdir()
                except OSError:
                    break  # not empty: something else is there, which stays

    def release(self) -> None:
        """Let go of the directory (it stays)."""
        if self.fd >= 0:
            os.close(self.fd)  # closing the descriptor drops the flock
            self.fd = -1

    def __enter__(self) -> DirClaim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _lock(fd: int) -> bool:
    """Exclusive, non-blocking flock: False when another process holds it."""
    import fcntl

    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    return True


def _lock_dir(p: Path) -> tuple[int, bool, os.stat_result] | None:
    """Open and lock directory `p`: (descriptor, locked, the directory's stat), None when
    it is gone (removed by a claimant that failed)."""
    import errno

    try:
        fd = os.open(p, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except FileNotFoundError:
        return None
    st = os.fstat(fd)
    try:
        return fd, _lock(fd), st
    except OSError as e:  # e.g. NFS cannot flock a read-only descriptor: a lock file
        os.close(fd)
        if e.errno not in (errno.EBADF, errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL):
            raise
    try:
        fd = os.open(p / CLAIM_LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except FileNotFoundError:
        return None
    return fd, _lock(fd), st


def claim_dir(path: str | Path, what: str = "--out", inputs: Iterable[str | Path] = ()) -> DirClaim:
    """Claim run folder `path` for this process, creating it (and its parents) if missing:
    of two commands claiming one folder, exactly one gets it and the other an
    OutputPathError, so a check such as "already holds a run" made after the claim is
    atomic with everything written under it. See `DirClaim` for what is kept."""
    p = check_output_dir(path, inputs, what)
    busy = OutputPathError(
        f"{what}: {path} is in use by another dsgnav command (it holds the directory); "
        "wait for it to end or choose another path"
    )
    for _ in range(10):  # another claimant may remove a folder it made and failed in
        try:
            created, parents = _make_dir(p, what)
            got = _lock_dir(p)
        except NotADirectoryError as e:
            raise OutputPathError(f"{what}: {path} is a file, not a directory") from e
        if got is None:
            continue
        fd, locked, st = got
        if not locked:
            os.close(fd)
            raise busy
        try:
            try:
                same = os.path.samestat(st, os.stat(p))
            except FileNotFoundError:
                same = False
            if same:
                return DirClaim(p, fd, created, parents)
        except BaseException:  # interrupted holding it: as if it had never been claimed
            claim = DirClaim(p, fd, created, parents)
            claim.rollback()
            claim.release()
            raise
        os.close(fd)  # the folder we locked was removed meanwhile: claim the one there now
    raise busy


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """For writers that take a file name (matplotlib's `savefig`, `np.save`): a temporary
    name beside `path` (same suffix, so the format follows), renamed over `path` with the
    usual mode on success: a reader sees the old file or the new one, never half; on
    failure the temporary file goes."""
    import tempfile

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=p.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        give_umask_mode(tmp)
        os.replace(tmp, p)
    finally:
        Path(tmp).unlink(missing_ok=True)
