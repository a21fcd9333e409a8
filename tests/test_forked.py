"""Writers in forked processes: they write, they report their errors, they never hang."""

from __future__ import annotations

from pathlib import Path

import pytest

from crane_sim.errors import CraneSimError
from crane_sim.io.forked import ForkedWriter, as_writer


def write_text(results: dict, folder: Path, name: str = "out.txt") -> None:
    (folder / name).write_text(results["text"])


def refuse(results: dict, folder: Path) -> None:
    raise CraneSimError(f"cannot write {results['text']}")


def test_writers_write_in_parallel_and_report_back(tmp_path: Path) -> None:
    writers = [ForkedWriter("test_forked", "write_text", name=f"{k}.txt") for k in range(3)]
    for k in range(3):
        as_writer(writers, k)({"text": "hello"}, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["0.txt", "1.txt", "2.txt"]
    assert (tmp_path / "2.txt").read_text() == "hello"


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
