"""Output writers in forked processes, started before the solve so that their imports overlap it.

Importing matplotlib (~0.35 s) or rerun (~0.4 s) takes longer than solving a maneuver. A
:class:`ForkedWriter` forks at once; the child imports the writer's module and waits. ``send``
gives it the results and the folder (pickled through a pipe) and returns at once, so several
writers draw in parallel; ``wait`` returns what the writer returned when the child has written,
and raises the child's error (a :class:`CraneSimError` as itself, anything else as a RuntimeError naming it).

Where ``os.fork`` does not exist, the writer runs in this process when waited for. Children end
with ``os._exit``: they never run this process's exit handlers or flush its buffers.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import pickle
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

_READY, _DONE, _FAILED = b"R", b"D", b"F"
_OPEN_ENDS: set[int] = set()
"""This process's ends of the pipes to its writer children: a child forked later closes them, or
an earlier child would never see its inbox close (end of file) while the later one lives."""


def _read_all(fd: int) -> bytes:
    chunks = []
    while chunk := os.read(fd, 1 << 20):
        chunks.append(chunk)
    return b"".join(chunks)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def _child(module: str, function: str, kwargs: dict[str, Any], inbox: int, outbox: int) -> None:
    """Import, report ready, wait for (results, folder), write, report done or the error."""
    try:
        writer = getattr(importlib.import_module(module), function)
        _write_all(outbox, _READY)
        data = _read_all(inbox)
        if not data:  # the parent gave up (bad input, failed solve, Ctrl-C): nothing to write
            return
        results, folder, late = pickle.loads(data)
        _write_all(outbox, _DONE + pickle.dumps(writer(results, folder, **kwargs, **late)))
    except BaseException as exc:  # every failure goes back to the parent, as itself if it can
        try:
            payload = pickle.dumps(exc)
            pickle.loads(payload)
        except Exception:
            payload = pickle.dumps(
                RuntimeError(f"{module}.{function}: {type(exc).__name__}: {exc}")
            )
        with contextlib.suppress(OSError):
            _write_all(outbox, _FAILED + payload)


class ForkedWriter:
    """``module.function(results, folder, **kwargs)`` run in a child process forked now; keyword
    arguments known only later (a command line parsed after the fork) come with :meth:`configure`."""

    def __init__(self, module: str, function: str, **kwargs: Any) -> None:
        self.module, self.function, self.kwargs = module, function, kwargs
        self.late: dict[str, Any] = {}
        self._pid: int | None = None
        self._payload: tuple[Any, Path] | None = None
        if not hasattr(os, "fork"):
            return
        inbox_r, inbox_w = os.pipe()
        outbox_r, outbox_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the child
            for fd in (inbox_w, outbox_r, *_OPEN_ENDS):
                os.close(fd)
            try:
                _child(module, function, kwargs, inbox_r, outbox_w)
            finally:
                os._exit(0)
        os.close(inbox_r)
        os.close(outbox_w)
        _OPEN_ENDS.update((inbox_w, outbox_r))
        self._pid, self._inbox, self._outbox = pid, inbox_w, outbox_r
        self._status: bytes | None = None

    def _status_byte(self) -> bytes:
        """Block until the child reports (ready, or an import failure)."""
        if self._status is None:
            self._status = os.read(self._outbox, 1) or _FAILED
        return self._status

    def check_import(self) -> None:
        """Raise the child's error if it could not import its writer (before anything is written)."""
        if self._pid is not None and self._status_byte() == _FAILED:
            self.wait()

    def configure(self, **kwargs: Any) -> None:
        """More keyword arguments for the writer, sent with the results (before :meth:`send`)."""
        self.late.update(kwargs)

    def send(self, results: Any, folder: Path) -> None:
        """Give the child what to write; returns at once (without fork: remembered for wait)."""
        if self._pid is None:
            self._payload = (results, folder)
            return
        if self._inbox < 0:
            return
        if self._status_byte() == _READY:
            with contextlib.suppress(BrokenPipeError):
                _write_all(self._inbox, pickle.dumps((results, folder, self.late)))
        self._close_inbox()

    def wait(self) -> Any:
        """The writer's return value, when the child has written; raise its error."""
        if self._pid is None:
            if self._payload is None:
                return None
            writer = getattr(importlib.import_module(self.module), self.function)
            return writer(*self._payload, **self.kwargs, **self.late)
        status = self._status_byte()
        if status == _READY:
            status = os.read(self._outbox, 1) or _FAILED
        detail = _read_all(self._outbox) if status in (_DONE, _FAILED) else b""
        self._reap()
        if status == _DONE:
            return pickle.loads(detail)
        try:
            error = pickle.loads(detail) if detail else None
        except Exception:
            error = None
        if isinstance(error, BaseException):
            raise error
        raise RuntimeError(f"the writer {self.module}.{self.function} died without a word")

    def cancel(self) -> None:
        """Tell the child there is nothing to write and reap it."""
        if self._pid is None:
            return
        self._close_inbox()
        self._reap()

    def _close_inbox(self) -> None:
        if self._inbox >= 0:
            os.close(self._inbox)
            _OPEN_ENDS.discard(self._inbox)
            self._inbox = -1

    def _reap(self) -> None:
        if self._pid is not None:
            self._close_inbox()
            with contextlib.suppress(ChildProcessError):
                os.waitpid(self._pid, 0)
            os.close(self._outbox)
            _OPEN_ENDS.discard(self._outbox)
            self._pid = None


def as_writer(writers: list[ForkedWriter], k: int) -> Callable[[Any, Path], None]:
    """A ``Results.write`` writer that hands the results to every forked writer, then waits for ``k``."""

    def write(results: Any, folder: Path) -> None:
        for writer in writers:
            writer.send(results, folder)
        writers[k].wait()

    return write
