"""Work handed out one item at a time to the processes that share it (forked after it was made).

The figures of a run are drawn by two processes. A fixed split leaves one process waiting at the
end for the other (their costs are estimates, and the other processes of a command slow each one
differently); with :class:`Tickets` each process takes the next figure when it is free, the
costliest first, so they finish within about one small figure of each other.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

__all__ = ["Tickets"]


class Tickets:
    """Indices handed out one at a time: :meth:`issue` puts them in order, :meth:`take` returns
    the next or None once all are taken, in whichever process of those forked from the maker
    calls it. A pipe holds one byte per index (at most 256 of them); a read of one byte is atomic,
    so no index goes to two processes. The tickets end when every process holding the pipe's
    write end has closed it: the issuer when it issues, each other one by :meth:`forked`."""

    def __init__(self) -> None:
        self._read, self._write = os.pipe()
        self._maker = os.getpid()

    def forked(self) -> None:
        """In a process forked from the maker, which only takes: let go of the write end."""
        if os.getpid() != self._maker and self._write >= 0:
            os.close(self._write)
            self._write = -1

    def issue(self, order: Sequence[int]) -> None:
        """Put the indices ``order`` up, in that order, and close the issuing end."""
        if any(not 0 <= k < 256 for k in order):
            raise ValueError(f"tickets are 0..255, got {list(order)}")
        view = memoryview(bytes(order))
        while view:
            view = view[os.write(self._write, view) :]
        os.close(self._write)
        self._write = -1

    def take(self) -> int | None:
        """The next index, or None when every one is taken (waits while some are still to come)."""
        byte = os.read(self._read, 1)
        return byte[0] if byte else None

    def close(self) -> None:
        """Let go of the pipe in this process."""
        for name in ("_read", "_write"):
            fd = getattr(self, name)
            if fd >= 0:
                os.close(fd)
                setattr(self, name, -1)
