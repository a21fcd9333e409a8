"""Output folders (runs, sweeps) written all or nothing, never losing a file the user put there.

A writer of folder ``NAME`` (:func:`staged_folder`):

1. claims it (:func:`claim_folder`): an exclusive lock keyed by the folder's path, so two crane-sim
   processes never write one folder at once (the second one stops with one line), and a tidy-up
   of what killed writers left beside it (below);
2. checks it (:func:`check_output_folder`): missing, empty, or an earlier output of the same kind
   whose every file and folder is listed in its manifest ``.crane-sim.json`` (checked recursively,
   so a user's ``figures/notes.tex`` is never deleted); a writable parent; no immutable entries;
3. writes everything into a hidden sibling ``.NAME.crane-sim-new.XXXXXXXX`` and lists it in the
   manifest;
4. swaps: renames the earlier folder aside to ``.NAME.crane-sim-old.XXXXXXXX``, renames the new
   one to ``NAME`` (undoing the first rename if that fails), then deletes the old one.

A writer killed at any point (SIGKILL included) leaves only those hidden siblings. The next claim
of ``NAME`` puts an old folder back when ``NAME`` is missing (killed between the two renames) and
deletes the rest, so nothing is lost and nothing is in the way.
"""

from __future__ import annotations

import array
import errno
import fcntl
import hashlib
import json
import os
import shutil
import stat
import tempfile
import threading
import warnings
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

from crane_sim.errors import CraneSimError

__all__ = [
    "MANIFEST",
    "OutputFolderError",
    "OutputWriteError",
    "check_output_folder",
    "claim_folder",
    "staged_folder",
]

MANIFEST = ".crane-sim.json"
"""The file listing what an output folder holds: ``{"kind": "run", "entries": [...]}``."""
NEW, OLD = "crane-sim-new", "crane-sim-old"
"""Tags of the hidden siblings: a folder being written, an earlier folder being replaced."""
STEM_BYTES = 100
"""Longest folder name kept whole in the siblings' names (the rest is replaced by a hash)."""

_FS_IOC_GETFLAGS = 0x80086601  # linux/fs.h: the inode flags chattr sets
_IMMUTABLE_OR_APPEND_ONLY = 0x00000010 | 0x00000020  # FS_IMMUTABLE_FL | FS_APPEND_FL


class OutputFolderError(CraneSimError):
    """The output folder cannot be used: a file, the current folder, not an earlier output of
    crane-sim, not writable, or being written by another crane-sim process."""


class OutputWriteError(CraneSimError):
    """Writing the output failed (disk full, I/O error, ...); the earlier folder is unchanged."""


# --------------------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------------------


def check_output_folder(folder: str | Path, kind: str, siblings: tuple[str, ...] = ()) -> None:
    """Refuse, before any work, a folder that a ``kind`` output ("run", "sweep") must not replace.

    ``siblings`` are the suffixes of folders the output keeps beside it (a sweep's ``.partial``):
    their names must be usable too (not longer than the file system allows).

    Raises:
        OutputFolderError: one line naming the folder and the reason: a symbolic link, a file, the
            current folder, a folder holding anything the earlier output did not write, a parent
            that cannot be written, an entry that cannot be deleted, a name too long, a loop.
    """
    target = _absolute(folder)
    where = f"output folder {_shown(folder)}"
    existing = _nearest_existing(target, where)
    if existing == target:
        if target.is_symlink():
            raise OutputFolderError(
                f"{where} is a symbolic link (to {os.readlink(target)}); give the folder itself "
                f"(a {kind} replaces its output folder)"
            )
        if not target.is_dir():
            raise OutputFolderError(f"{where}: a file of that name exists")
        cwd = Path.cwd().resolve()
        if target.resolve() == cwd or target.resolve() in cwd.parents:
            raise OutputFolderError(
                f"{where}: refusing to replace the current folder or one that contains it"
            )
        _check_replaceable(target, kind, where)
        _probe_writable(target.parent, where)
        _check_deletable(target, where)
    else:
        if not existing.is_dir():
            raise OutputFolderError(f"{where}: {existing} is a file, not a folder")
        _probe_writable(existing, where)
    for suffix in siblings:  # found only when the output is half done otherwise
        _nearest_existing(target.with_name(target.name + suffix), where)


def _shown(path: str | Path) -> str:
    """A path for a message: whole up to 120 characters, else its start and end."""
    text = str(path)
    return text if len(text) <= 120 else f"{text[:60]}...{text[-50:]}"


def _absolute(folder: str | Path) -> Path:
    return Path(os.path.abspath(os.fspath(folder)))


def _nearest_existing(target: Path, where: str) -> Path:
    """``target`` or its nearest ancestor that exists (as a name: symbolic links not followed)."""
    for path in (target, *target.parents):
        try:
            mode = os.lstat(path).st_mode
        except (FileNotFoundError, NotADirectoryError):  # a file above: found further up
            continue
        except OSError as exc:  # a loop of symbolic links, a name too long, no permission ...
            raise OutputFolderError(f"{where}: cannot use {_shown(path)}: {_reason(exc)}") from None
        if path == target and stat.S_ISLNK(mode):
            return path  # the caller refuses it, wherever it points
        try:
            os.stat(path)  # through symbolic links: a loop or a dangling link shows here
        except OSError as exc:
            raise OutputFolderError(f"{where}: cannot use {_shown(path)}: {_reason(exc)}") from None
        return path
    raise OutputFolderError(f"{where}: no part of the path exists")  # pragma: no cover (/ exists)


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "a name in the path is longer than the file system allows (255 bytes)"
    return exc.strerror or str(exc)


def _probe_writable(folder: Path, where: str) -> None:
    """Create and remove an empty folder in ``folder``: the only test that tells the truth
    (read-only mounts, immutable folders, /proc, permissions, root or not)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".crane-sim-probe.", dir=folder))
    except OSError as exc:
        raise OutputFolderError(
            f"{where}: cannot create folders in {folder}: {_reason(exc)}"
        ) from None


def _check_replaceable(target: Path, kind: str, where: str) -> None:
    """An empty folder, or an earlier ``kind`` output holding only what its manifest lists."""
    names = sorted(os.listdir(target))
    if not names:
        return
    listed = _manifest_entries(target, kind, where, names)
    foreign = [entry for entry in _entries(target) if entry not in listed]
    if foreign:
        shown = ", ".join(foreign[:3]) + (
            f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
        )
        raise OutputFolderError(
            f"{where} holds what crane-sim did not write there ({shown}); a {kind} replaces its "
            "output folder, so move those away or choose another folder"
        )


def _manifest_entries(target: Path, kind: str, where: str, names: list[str]) -> set[str]:
    try:
        manifest = json.loads((target / MANIFEST).read_text(encoding="utf-8"))
        found, entries = manifest["kind"], set(manifest["entries"])
    except (OSError, ValueError, KeyError, TypeError):
        shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
        raise OutputFolderError(
            f"{where} exists and is not a crane-sim {kind} folder ({shown}; no readable {MANIFEST}, "
            f"which crane-sim writes in every output folder); a {kind} replaces its output "
            "folder, so choose another folder or empty this one"
        ) from None
    if found != kind:
        raise OutputFolderError(
            f"{where} is a crane-sim {found} folder, not a {kind} folder; choose another folder"
        )
    return entries | {MANIFEST}


def _entries(root: Path) -> list[str]:
    """Every entry below ``root`` as a relative path, folders with a trailing "/" (links not
    followed), sorted."""
    out: list[str] = []
    pending = [root]
    while pending:
        folder = pending.pop()
        with os.scandir(folder) as scan:
            for entry in scan:
                relative = Path(entry.path).relative_to(root).as_posix()
                if entry.is_dir(follow_symlinks=False):
                    out.append(relative + "/")
                    pending.append(Path(entry.path))
                else:
                    out.append(relative)
    return sorted(out)


def _check_deletable(target: Path, where: str) -> None:
    """Every folder in ``target`` writable and nothing immutable or append-only (chattr +i/+a):
    otherwise the earlier output could not be removed after the new one is in place."""
    for relative in ["", *_entries(target)]:
        path = target / relative
        if _locked_by_flags(path):
            raise OutputFolderError(
                f"{where}: {path} is immutable or append-only (chattr), so crane-sim cannot "
                "replace the folder; clear the flag (chattr -i / -a) or choose another folder"
            )
        is_folder = relative.endswith("/") or not relative
        if is_folder and not os.access(path, os.W_OK | os.X_OK):
            raise OutputFolderError(
                f"{where}: {path} is not writable, so crane-sim cannot replace the folder"
            )


def _locked_by_flags(path: Path) -> bool:
    """True if the inode has the immutable or append-only flag (Linux; False where unknown)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    except OSError:  # a symbolic link, no read permission: nothing to learn
        return False
    try:
        flags = array.array("l", [0])
        fcntl.ioctl(fd, _FS_IOC_GETFLAGS, flags, True)
    except OSError:  # a file system without inode flags
        return False
    finally:
        os.close(fd)
    return bool(flags[0] & _IMMUTABLE_OR_APPEND_ONLY)


# --------------------------------------------------------------------------------------------------
# claim: lock and tidy up
# --------------------------------------------------------------------------------------------------

_held = threading.local()


@contextmanager
def claim_folder(folder: str | Path) -> Iterator[None]:
    """Hold ``folder`` against other crane-sim processes (re-entrant in one thread).

    The lock is a file in the temporary folder keyed by the folder's real path, so taking it
    writes nothing beside the output folder. The first claim also tidies up after killed writers
    (see the module's docstring).

    Raises:
        OutputFolderError: another crane-sim process holds the folder (its pid is named).
    """
    target = _absolute(folder)
    key = _lock_path(target)
    held: dict[Path, int] = _held.__dict__.setdefault("counts", {})
    if key in held:
        held[key] += 1
        try:
            yield
        finally:
            held[key] -= 1
        return
    fd = _lock(key, folder)
    held[key] = 1
    try:
        _tidy(target)
        yield
    finally:
        del held[key]
        with suppress(FileNotFoundError):
            os.unlink(key)  # before unlocking: a process about to lock it sees it is gone
        os.close(fd)


def _lock_path(target: Path) -> Path:
    real = Path(os.path.realpath(target.parent)) / target.name
    digest = hashlib.sha256(os.fsencode(real)).hexdigest()[:32]
    return Path(tempfile.gettempdir()) / f"crane-sim-locks-{os.getuid()}" / f"{digest}.lock"


def _lock(key: Path, folder: str | Path) -> int:
    """An open, exclusively locked lock file ``key`` holding this process's pid."""
    try:
        key.parent.mkdir(mode=0o700, exist_ok=True)
    except OSError as exc:
        raise OutputFolderError(
            f"output folder {folder}: cannot create the lock folder {key.parent}: {_reason(exc)}"
        ) from None
    while True:
        fd = os.open(key, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise OutputFolderError(
                f"output folder {_shown(folder)} is being written by another crane-sim process (pid "
                f"{owner}); wait for it to finish or choose another folder"
            ) from None
        try:
            current = os.stat(key).st_ino
        except FileNotFoundError:
            current = None
        if current == os.fstat(fd).st_ino:  # not a file its last holder unlinked meanwhile
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            return fd
        os.close(fd)


def _sibling_prefix(target: Path, tag: str) -> str:
    """``.NAME.<tag>.``, NAME shortened with a hash beyond STEM_BYTES bytes."""
    raw = os.fsencode(target.name)
    stem = target.name
    if len(raw) > STEM_BYTES:
        head = raw[: STEM_BYTES - 9].decode(errors="ignore")
        stem = f"{head}~{hashlib.sha256(raw).hexdigest()[:8]}"
    return f".{stem}.{tag}."


def _siblings(target: Path, tag: str) -> list[Path]:
    prefix = _sibling_prefix(target, tag)
    try:
        names = os.listdir(target.parent)
    except OSError:
        return []
    return [target.parent / name for name in names if name.startswith(prefix)]


def _tidy(target: Path) -> None:
    """Undo what a killed writer of ``target`` left: restore an old folder whose replacement never
    arrived, delete folders being written and old folders already replaced."""
    stale_new, stale_old = _siblings(target, NEW), _siblings(target, OLD)
    if not os.path.lexists(target):
        complete = [p for p in stale_old if (p / MANIFEST).is_file()]
        if complete:
            newest = max(complete, key=lambda p: p.stat().st_mtime)
            os.rename(newest, target)
            stale_old.remove(newest)
    for path in stale_new + stale_old:
        shutil.rmtree(path, ignore_errors=True)


# --------------------------------------------------------------------------------------------------
# the writer
# --------------------------------------------------------------------------------------------------


@contextmanager
def staged_folder(folder: str | Path, kind: str) -> Iterator[Path]:
    """A hidden sibling folder to write a ``kind`` output into; it replaces ``folder`` only if the
    block succeeds, atomically (see the module's docstring).

    Raises:
        OutputFolderError: from :func:`claim_folder` and :func:`check_output_folder`, before the
            block runs.
    """
    target = _absolute(folder)
    with claim_folder(target):
        check_output_folder(folder, kind)
        target.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=_sibling_prefix(target, NEW), dir=target.parent))
        umask = os.umask(0)
        os.umask(umask)
        staging.chmod(0o777 & ~umask)  # mkdtemp makes it private; an output folder is ordinary
        try:
            yield staging
            entries = _entries(staging)
            manifest = {"kind": kind, "entries": entries}
            (staging / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", "utf-8")
            if os.path.isdir(target):  # again: the user may have added a file while we wrote
                _check_replaceable(target, kind, f"output folder {_shown(folder)}")
            _swap(staging, target)
        except BaseException as exc:
            shutil.rmtree(staging, ignore_errors=True)
            if isinstance(exc, OSError):
                raise OutputWriteError(
                    f"writing {_shown(folder)} failed: {_reason(exc)}"
                    f"{'' if exc.filename is None else f' ({exc.filename})'}; nothing was "
                    "replaced"
                ) from exc
            raise


def _swap(staging: Path, target: Path) -> None:
    """Put ``staging`` in the place of ``target``: old aside, new in (undone on failure), old out."""
    aside = None
    if os.path.lexists(target):
        aside = Path(tempfile.mkdtemp(prefix=_sibling_prefix(target, OLD), dir=target.parent))
        os.rename(target, aside)  # onto the empty folder mkdtemp made: one atomic rename
    try:
        os.rename(staging, target)
    except BaseException:
        if aside is not None:
            os.rename(aside, target)
        raise
    if aside is not None:
        try:
            shutil.rmtree(aside)
        except OSError as exc:  # the new output is in place; the next claim tries again
            warnings.warn(
                f"the earlier {target} was replaced but could not be deleted from {aside}: "
                f"{_reason(exc)}",
                stacklevel=3,
            )
