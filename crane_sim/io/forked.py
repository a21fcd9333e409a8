"""Output writers in forked processes, started before the solve so that their imports overlap it.

Importing matplotlib (~0.35 s) or rerun (~0.4 s) takes longer than solving a maneuver. A
:class:`ForkedWriter` forks at once; the child imports the writer's module and waits. ``send``
gives it the results and the folder (pickled through a pipe) and returns at once, so several
writers draw in parallel; ``wait`` returns what the writer returned when the child has written,
and raises the child's error: a :class:`CraneSimError` (or an interrupt) as itself, anything else,
or a child that died, as one :class:`OutputWriteError` line naming the writer. ``cancel`` stops a
child and reaps it (SIGTERM: the child stops its own writers in turn, then exits at once).
Children ignore SIGINT: a Ctrl-C at a terminal reaches the whole process group, and the parent,
interrupted, cancels them.

Where ``os.fork`` does not exist, the writer runs in this process when waited for. Children end
with ``os._exit``: they never run this process's exit handlers or flush its buffers.
"""

from __future__ import annotations

import contextlib
import gc
import importlib
import os
import pickle
import select
import signal
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from crane_sim.errors import CraneSimError
from crane_sim.io.folders import OutputWriteError

_READY, _DONE, _FAILED = b"R", b"D", b"F"
_INTERRUPTS = {signal.SIGINT, signal.SIGTERM}
CANCEL_GRACE_S = 5.0
"""How long a cancelled child has to end on SIGTERM before it is killed."""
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


class _Died(Exception):
    """A child that ended without reporting (killed, or exited from inside its writer)."""


_CHILDREN: set[int] = set()
"""This process's writer children not reaped yet."""


def _stop(signum: int, frame: Any) -> None:
    """A cancelled child (SIGTERM) stops at once: its own writer children stopped and reaped
    first (they write into the same staging folder), then it exits without unwinding. Raising an
    interrupt instead could be swallowed by the callback it lands in (a weakref's, printed as
    "Exception ignored") and the writer would go on drawing."""
    for pid in _CHILDREN:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGTERM)
    for pid in _CHILDREN:
        with contextlib.suppress(ChildProcessError):
            os.waitpid(pid, 0)
    os._exit(1)


def _noting(noted: list[int]) -> dict[int, Any]:
    """This process's Python handlers of the interrupts replaced by one that appends the signal
    to ``noted`` (in the main thread; elsewhere none runs in this thread): the replaced ones."""
    previous = {}
    with contextlib.suppress(ValueError):  # not the main thread
        for signum in _INTERRUPTS:
            handler = signal.getsignal(signum)
            if callable(handler):  # SIG_DFL, SIG_IGN and C handlers raise nothing here
                previous[signum] = signal.signal(signum, lambda s, f: noted.append(s))
    return previous


def _let_in(mask: set, previous: dict[int, Any], noted: list[int]) -> None:
    """Undo :func:`_noting` and restore this thread's signal ``mask``, then raise each noted
    signal again, for its own handler."""
    signal.pthread_sigmask(signal.SIG_SETMASK, mask)
    for signum, handler in previous.items():
        signal.signal(signum, handler)
    for signum in dict.fromkeys(noted):
        signal.raise_signal(signum)


@contextlib.contextmanager
def interrupts_held() -> Iterator[set]:
    """Ctrl-C and SIGTERM held for the block (this thread blocks them and, as another thread may
    take them, this process's handlers only note them; raised again when it ends, for their own
    handlers). Yields the signal mask the block ends with (a child forked in it restores it)."""
    noted: list[int] = []
    previous = _noting(noted)
    held = signal.pthread_sigmask(signal.SIG_BLOCK, [])  # the mask to restore: unchanged
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, _INTERRUPTS)
        yield held
    finally:
        _let_in(held, previous, noted)


def cancel_all(writers: Iterable[Any]) -> None:
    """Cancel every one of ``writers`` (anything with ``cancel``), interrupts held till the last
    is stopped: a second Ctrl-C would otherwise end the loop and leave the rest writing, maybe
    into a staging folder about to be removed."""
    with interrupts_held():
        for writer in writers:
            writer.cancel()


@contextlib.contextmanager
def _collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block (a writer importing its library), and
    what the block made then frozen out of later collections: importing matplotlib or rerun makes
    ~6e4 objects, and the collector's passes over them (and over numpy's) took ~30 % of either
    import's CPU time. The few thousand objects the import leaves unreachable are not collected:
    a writer process lives for one run's outputs."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        gc.freeze()
        if enabled:
            gc.enable()


def _prepared(module: Any, prepare: str | None) -> contextlib.AbstractContextManager[dict]:
    """``module.prepare()`` (a context manager yielding more keyword arguments for the writer),
    or nothing to prepare."""
    return getattr(module, prepare)() if prepare else contextlib.nullcontext({})


def _child(
    module: str,
    function: str,
    prepare: str | None,
    kwargs: dict[str, Any],
    inbox: int,
    outbox: int,
    mask: set,
) -> None:
    """Import, prepare, report ready, wait for (results, folder), write, report done or the
    error."""
    try:
        with contextlib.suppress(ValueError):  # not the main thread: SIGTERM just ends it
            signal.signal(signal.SIGTERM, _stop)  # cancelled
            signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent cancels it
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a held interrupt arrives here
        with _collector_paused():
            imported = importlib.import_module(module)
        writer = getattr(imported, function)
        with _prepared(imported, prepare) as prepared:
            _write_all(outbox, _READY)
            data = _read_all(inbox)
            if not data:  # the parent gave up (bad input, failed solve, Ctrl-C): nothing to write
                return
            results, folder, late = pickle.loads(data)
            written = writer(results, folder, **kwargs, **late, **prepared)
        _write_all(outbox, _DONE + pickle.dumps(written))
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
    arguments known only later (a command line parsed after the fork) come with :meth:`configure`.

    ``prepare`` names a function of ``module`` returning a context manager, entered in the child
    after the import and before it reports ready (work that needs no results: fonts, helper
    processes) and left once the writer has returned or failed; what it yields (a dict) is more
    keyword arguments for the writer.
    """

    def __init__(self, module: str, function: str, prepare: str | None = None, **kwargs: Any):
        self.module, self.function, self.kwargs = module, function, kwargs
        self.prepare = prepare
        self.late: dict[str, Any] = {}
        self._pid: int | None = None
        self._payload: tuple[Any, Path] | None = None
        if not hasattr(os, "fork"):
            return
        sys.stdout.flush()
        sys.stderr.flush()
        # An interrupt during the fork, raised in its at-fork hooks, would be printed and lost;
        # raised as os.fork returns, it would lose the child's pid. So interrupts are held until
        # the child is recorded (the child inherits the blocked mask until it has its own
        # handlers); one raised then cancels this child, as no writer is returned to cancel it.
        ends: list[int] = []
        self._status: bytes | None = None
        try:
            with interrupts_held() as held:
                ends += os.pipe()
                ends += os.pipe()
                pid = os.fork()
                inbox_r, inbox_w, outbox_r, outbox_w = ends
                if pid == 0:  # the child
                    for fd in (inbox_w, outbox_r, *_OPEN_ENDS):
                        os.close(fd)
                    _OPEN_ENDS.clear()  # closed: their numbers may come back as its own pipes
                    _CHILDREN.clear()  # its parent's, not its own
                    try:
                        _child(module, function, prepare, kwargs, inbox_r, outbox_w, held)
                    finally:
                        os._exit(0)
                _CHILDREN.add(pid)  # before a SIGTERM can stop this process (and its children)
                os.close(inbox_r)
                os.close(outbox_w)
                _OPEN_ENDS.update((inbox_w, outbox_r))
                self._pid, self._inbox, self._outbox = pid, inbox_w, outbox_r
        except BaseException:
            if self._pid is not None:
                self.cancel()
            else:
                for fd in ends:
                    os.close(fd)
            raise

    def _status_byte(self) -> bytes:
        """Block until the child reports (ready, or an import failure)."""
        if self._status is None:
            self._status = os.read(self._outbox, 1) or _FAILED
        return self._status

    def check_import(self) -> None:
        """Raise ImportError if the child could not import its writer (before anything is written),
        or KeyboardInterrupt if it was interrupted meanwhile."""
        if self._pid is None or self._status_byte() != _FAILED:
            return
        error = self._failure(_read_all(self._outbox), self._reap())
        if isinstance(error, ImportError | KeyboardInterrupt):
            raise error
        from crane_sim.checks import one_line  # numpy: not imported at the command line's start

        raise ImportError(one_line(f"{type(error).__name__}: {error}"))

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
        """The writer's return value, when the child has written; raise its error (one line)."""
        if self._pid is None:
            if self._payload is None:
                return None
            imported = importlib.import_module(self.module)
            with _prepared(imported, self.prepare) as prepared:
                writer = getattr(imported, self.function)
                return writer(*self._payload, **self.kwargs, **self.late, **prepared)
        status = self._status_byte()
        if status == _READY:
            status = os.read(self._outbox, 1) or _FAILED
        detail = _read_all(self._outbox)
        exit_status = self._reap()
        if status == _DONE:
            return pickle.loads(detail)
        error = self._failure(detail, exit_status)
        if isinstance(error, CraneSimError | KeyboardInterrupt):
            raise error
        what = "" if isinstance(error, _Died) else f"{type(error).__name__}: "
        from crane_sim.checks import one_line  # numpy: not imported at the command line's start

        raise OutputWriteError(
            one_line(f"the writer {self.module}.{self.function} failed: {what}{error}")
        )

    def _failure(self, detail: bytes, exit_status: int) -> BaseException:
        """The child's error from its report, or what ended a child that died without one."""
        with contextlib.suppress(Exception):
            error = pickle.loads(detail)
            if isinstance(error, BaseException):
                return error
        if os.WIFSIGNALED(exit_status):
            how = f"killed by signal {signal.Signals(os.WTERMSIG(exit_status)).name}"
        else:
            how = f"exit status {os.waitstatus_to_exitcode(exit_status)}"
        return _Died(f"its process died without a word ({how})")

    def cancel(self) -> None:
        """Stop the child (whatever it is doing: importing, waiting, writing) and reap it: SIGTERM,
        and SIGKILL if it has not ended :data:`CANCEL_GRACE_S` later (stuck in a C call)."""
        if self._pid is None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.kill(self._pid, signal.SIGTERM)
        deadline = time.monotonic() + CANCEL_GRACE_S
        pause = 0.001
        with contextlib.suppress(ChildProcessError):
            while os.waitpid(self._pid, os.WNOHANG) == (0, 0):
                if time.monotonic() > deadline:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(self._pid, signal.SIGKILL)
                    break
                time.sleep(pause)
                pause = min(2 * pause, 0.05)
        self._reap()

    def _close_inbox(self) -> None:
        if self._inbox >= 0:
            os.close(self._inbox)
            _OPEN_ENDS.discard(self._inbox)
            self._inbox = -1

    def _reap(self) -> int:
        """Close the pipes and wait for the child; its wait status (0 if already reaped)."""
        status = 0
        if self._pid is not None:
            self._close_inbox()
            with contextlib.suppress(ChildProcessError):
                _, status = os.waitpid(self._pid, 0)
            os.close(self._outbox)
            _OPEN_ENDS.discard(self._outbox)
            _CHILDREN.discard(self._pid)
            self._pid = None
        return status


@dataclass
class Sent:
    """A forked writer that has the results (a ``Results.write`` pending writer): :meth:`wait`
    for it (then call ``then``, e.g. a progress bar's next stage), or :meth:`cancel` it."""

    writer: ForkedWriter
    then: Callable[[], None] | None = None

    def wait(self) -> Any:
        value = self.writer.wait()
        if self.then is not None:
            self.then()
        return value

    def cancel(self) -> None:
        self.writer.cancel()


def by_readiness(writers: Sequence[ForkedWriter]) -> Iterator[ForkedWriter]:
    """``writers`` in the order their children report (ready, or failed to import), each as it
    does; one that has reported already, or runs in this process, at once."""
    waiting = list(writers)
    while waiting:
        reported = [w for w in waiting if w._pid is None or w._status is not None]
        if not reported:
            readable, _, _ = select.select([w._outbox for w in waiting], [], [])
            reported = [w for w in waiting if w._outbox in readable]
            for writer in reported:
                writer._status_byte()  # there: it does not block
        for writer in reported:
            waiting.remove(writer)
            yield writer


def as_writer(
    writers: list[ForkedWriter],
    k: int,
    then: Callable[[], None] | None = None,
    check: Callable[[ForkedWriter], None] | None = None,
) -> Callable[[Any, Path], Sent]:
    """A ``Results.write`` writer that hands the results to every forked writer (once) and
    returns the ``k``-th as :class:`Sent`.

    Each writer gets them as soon as it is ready (:func:`by_readiness`), not after the slowest
    import: first ``check``-ed (e.g. that it imported; raising stops them all, every one already
    writing stopped and reaped before the error goes on).
    """

    def write(results: Any, folder: Path) -> Sent:
        try:
            for writer in by_readiness(writers):
                if check is not None:
                    check(writer)
                writer.send(results, folder)
        except BaseException:
            cancel_all(writers)
            raise
        return Sent(writers[k], then)

    return write
