"""Writers in forked processes: they write, they report their errors, they never hang."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterable
from pathlib import Path

import pytest

from crane_sim.errors import CraneSimError
from crane_sim.io.folders import OutputWriteError
from crane_sim.io.forked import ForkedWriter, as_writer


def write_text(results: dict, folder: Path, name: str = "out.txt") -> None:
    (folder / name).write_text(results["text"])


def refuse(results: dict, folder: Path) -> None:
    raise CraneSimError(f"cannot write {results['text']}")


def test_writers_write_in_parallel_and_report_back(tmp_path: Path) -> None:
    writers = [ForkedWriter("test_forked", "write_text", name=f"{k}.txt") for k in range(3)]
    done: list[int] = []
    sent = [
        as_writer(writers, k, lambda k=k: done.append(k))({"text": "hi"}, tmp_path)
        for k in range(3)
    ]
    for each in sent:
        each.wait()
    assert done == [0, 1, 2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0.txt", "1.txt", "2.txt"]
    assert (tmp_path / "2.txt").read_text() == "hi"


def test_cancelled_writers_end_without_writing(tmp_path: Path) -> None:
    """Several children at once: each must see its own pipe close (none holds another's open)."""
    writers = [ForkedWriter("test_forked", "write_text") for _ in range(3)]
    for writer in writers:
        writer.cancel()
    assert list(tmp_path.iterdir()) == []


def test_a_writer_error_comes_back_as_itself(tmp_path: Path) -> None:
    writer = ForkedWriter("test_forked", "refuse")
    writer.send({"text": "this"}, tmp_path)
    with pytest.raises(CraneSimError, match="cannot write this"):
        writer.wait()


def test_a_writer_that_cannot_be_imported_says_so_before_anything_is_sent() -> None:
    writer = ForkedWriter("crane_sim.no_such_module", "write")
    with pytest.raises(ImportError, match="no_such_module"):
        writer.check_import()
    writer.cancel()


def crash(results: dict, folder: Path) -> None:
    raise ValueError(f"no room for\n{results['text']}")


def die(results: dict, folder: Path) -> None:
    os.kill(os.getpid(), signal.SIGKILL)


def sleep(results: dict, folder: Path) -> None:
    (folder / "started").write_text("")
    time.sleep(60)


def _reaped(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


def test_any_other_error_in_the_child_is_one_line_naming_the_writer(tmp_path: Path) -> None:
    writer = ForkedWriter("test_forked", "crash")
    pid = writer._pid
    writer.send({"text": "this"}, tmp_path)
    with pytest.raises(OutputWriteError) as error:
        writer.wait()
    assert str(error.value) == ("the writer test_forked.crash failed: ValueError: no room for this")
    assert _reaped(pid)


def test_a_child_that_dies_is_named_with_its_signal(tmp_path: Path) -> None:
    writer = ForkedWriter("test_forked", "die")
    writer.send({}, tmp_path)
    with pytest.raises(OutputWriteError, match=r"^the writer test_forked.die failed: its process "
                       r"died without a word \(killed by signal SIGKILL\)$"):  # fmt: skip
        writer.wait()


def test_cancel_stops_a_writer_at_work_and_reaps_it(tmp_path: Path) -> None:
    writer = ForkedWriter("test_forked", "sleep")
    pid = writer._pid
    writer.send({}, tmp_path)
    while not (tmp_path / "started").exists():
        time.sleep(0.01)
    start = time.monotonic()
    writer.cancel()
    assert time.monotonic() - start < 5.0
    assert _reaped(pid)


def test_an_import_that_fails_otherwise_is_an_import_error(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "broken_writer.py").write_text("raise RuntimeError('no display')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    writer = ForkedWriter("broken_writer", "write")
    with pytest.raises(ImportError, match=r"^RuntimeError: no display$"):
        writer.check_import()
    writer.cancel()


def test_a_writer_imports_its_module_with_the_collector_paused(tmp_path: Path, monkeypatch) -> None:
    """The child imports the writer's module with the cyclic garbage collector off (its passes over
    matplotlib's or rerun's new objects cost ~30 % of the import), then freezes what the import
    made and collects again while it writes."""
    (tmp_path / "collector_probe.py").write_text(
        "import gc\n"
        "COLLECTING_WHILE_IMPORTED = gc.isenabled()\n"
        "MADE = [[] for _ in range(1000)]\n"
        "def write(results, folder):\n"
        "    return COLLECTING_WHILE_IMPORTED, gc.isenabled(), gc.get_freeze_count()\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    writer = ForkedWriter("collector_probe", "write")
    writer.send({}, tmp_path)
    while_imported, while_writing, frozen = writer.wait()
    assert (while_imported, while_writing) == (False, True)
    assert frozen >= 1000  # the module's lists among them


PREPARED_PROBE = """
import contextlib, os
from collections.abc import Iterable
from pathlib import Path

from crane_sim.io.forked import ForkedWriter

LOG = Path(__file__).with_name("log.txt")


def idle(results, folder):
    pass


@contextlib.contextmanager
def ready():
    helper = ForkedWriter("prepared_probe", "idle")  # the writer's own writer
    LOG.open("a").write(f"prepared {helper._pid} ")
    try:
        yield {"token": os.getpid()}
    finally:
        helper.cancel()
        LOG.open("a").write("left")


def write(results, folder, token):
    LOG.open("a").write("wrote ")
    return token
"""


@pytest.mark.parametrize("sent", [True, False])
def test_a_writer_prepares_before_it_reports_ready_and_leaves_after_it_wrote(
    tmp_path: Path, monkeypatch, sent: bool
) -> None:
    """``prepare``: entered in the child after the import and before it reports ready (so a
    failure there comes before anything is written), what it yields given to the writer, left
    once the writer returned. A writer cancelled meanwhile exits at once, without leaving it, but
    not before it stopped and reaped its own writer children."""
    (tmp_path / "prepared_probe.py").write_text(PREPARED_PROBE)
    monkeypatch.syspath_prepend(str(tmp_path))
    log = tmp_path / "log.txt"
    writer = ForkedWriter("prepared_probe", "write", prepare="ready")
    writer.check_import()  # returns once the child is ready
    prepared, helper = log.read_text().split()
    assert prepared == "prepared"
    if sent:
        writer.send({}, tmp_path)
        assert writer.wait() not in (None, os.getpid())  # the child's own token
        assert log.read_text() == f"prepared {helper} wrote left"
    else:
        writer.cancel()
        assert log.read_text() == f"prepared {helper} "
        with pytest.raises(ProcessLookupError):  # stopped and reaped by the cancelled writer
            os.kill(int(helper), 0)


def test_writers_get_the_results_as_they_become_ready_and_a_failed_check_stops_all(
    tmp_path: Path, monkeypatch
) -> None:
    """as_writer hands each writer the results once its child is ready, the first ready first
    (not after the slowest import); a check that raises stops every writer, also the one already
    writing, before the error goes on."""
    (tmp_path / "slow_probe.py").write_text("import time\ntime.sleep(0.2)\nwrite = None\n")
    (tmp_path / "late_probe.py").write_text(
        "import time\nfrom pathlib import Path\n"
        "def write(results, folder):\n"
        "    time.sleep(0.6)\n"
        "    (Path(folder) / 'late.txt').write_text('written')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    slow, late = ForkedWriter("slow_probe", "write"), ForkedWriter("late_probe", "write")
    order: list[str] = []

    def check(writer: ForkedWriter) -> None:
        order.append(writer.module)
        if writer is slow:
            raise CraneSimError("the slow one cannot write")

    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(CraneSimError, match="cannot write"):
        as_writer([slow, late], 0, check=check)({}, out)
    assert order == ["late_probe", "slow_probe"]  # the ready one first, and it was sent
    time.sleep(0.8)  # long enough for the late writer to have written, had it not been stopped
    assert list(out.iterdir()) == []


def test_an_interrupt_that_arrives_during_the_fork_leaves_no_child(monkeypatch) -> None:
    """An interrupt during the fork is held until the parent runs its own code again, and then
    raised out of the constructor, which returns no writer to cancel: the child must be stopped
    and reaped there, not left waiting for results on a pipe this process keeps open."""
    forked: list[int] = []
    real_fork = os.fork

    def fork_then_interrupted() -> int:
        pid = real_fork()
        if pid:
            forked.append(pid)
            os.kill(os.getpid(), signal.SIGINT)  # held (blocked) until the fork is through
        return pid

    monkeypatch.setattr(os, "fork", fork_then_interrupted)
    with pytest.raises(KeyboardInterrupt):
        ForkedWriter("test_forked", "write_text")
    assert _reaped(forked[0])
    # another thread (a notebook's, a progress bar's) takes the signal this one blocks, and its
    # handler runs in this thread as soon as os.fork returns, before the pid is kept
    idle = threading.Event()
    other = threading.Thread(target=idle.wait)
    other.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            ForkedWriter("test_forked", "write_text")
    finally:
        idle.set()
        other.join()
    assert _reaped(forked[1])


def test_an_interrupt_raised_as_the_fork_holds_signals_leaves_them_unheld(monkeypatch) -> None:
    """Whatever raises once the interrupts are held for the fork (the call that holds them runs the
    handler of one that came just before, unless that handler only notes it): the mask must be
    restored, or this process (a notebook) would never see a Ctrl-C again and its later children
    could not be cancelled."""
    real_sigmask = signal.pthread_sigmask

    def sigmask_interrupted(how: int, mask: Iterable[int]) -> set[int]:
        previous = real_sigmask(how, mask)
        if how == signal.SIG_BLOCK and signal.SIGINT in set(mask):
            raise KeyboardInterrupt  # what the handler of a signal that came just before raises
        return previous

    monkeypatch.setattr(signal, "pthread_sigmask", sigmask_interrupted)
    open_before = set(os.listdir("/proc/self/fd"))
    with pytest.raises(KeyboardInterrupt):
        ForkedWriter("test_forked", "write_text")
    monkeypatch.undo()
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])
    assert set(os.listdir("/proc/self/fd")) <= open_before


def test_a_second_interrupt_while_writers_are_cancelled_stops_them_all_first(
    tmp_path: Path, monkeypatch
) -> None:
    """cancel_all holds Ctrl-C till every writer is stopped: an interrupt that arrives while the
    first is cancelled is raised after the last one is reaped, not in the middle of the loop."""
    from crane_sim.io.forked import cancel_all

    writers = [ForkedWriter("test_forked", "sleep") for _ in range(2)]
    for writer in writers:
        writer.send({}, tmp_path)
    first_cancel = writers[0].cancel

    def interrupted_cancel() -> None:
        os.kill(os.getpid(), signal.SIGINT)  # the second Ctrl-C, while cancelling
        first_cancel()

    monkeypatch.setattr(writers[0], "cancel", interrupted_cancel)
    with pytest.raises(KeyboardInterrupt):
        cancel_all(writers)
    assert [writer._pid for writer in writers] == [None, None]  # both stopped and reaped


IGNORES_SIGTERM = """
import signal, time

def write(results, folder):
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    time.sleep(60)
"""


def test_a_child_that_does_not_end_on_sigterm_is_killed(tmp_path: Path, monkeypatch) -> None:
    """cancel: SIGKILL once the grace after SIGTERM is over (a child stuck in a C call), so that
    cancelling never hangs."""
    import crane_sim.io.forked as forked

    (tmp_path / "stubborn_probe.py").write_text(IGNORES_SIGTERM)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(forked, "CANCEL_GRACE_S", 0.3)
    writer = ForkedWriter("stubborn_probe", "write")
    writer.send({}, tmp_path)
    time.sleep(0.3)  # writing (SIGTERM ignored) by now
    start = time.monotonic()
    writer.cancel()
    assert writer._pid is None and 0.25 < time.monotonic() - start < 3.0
