"""Storage watched from outside the writer: recording that stops while the loop runs, and a
database file deleted under the service.

The writer reports the errors it sees; these are the failures it cannot see. A subscriber that
stopped handing samples over, or a batch stuck behind a lock that never raises, leaves
``written`` flat while the loop's cycles advance: :class:`StallWatch` raises an alarm then (and
clears it when writing resumes). A SQLite file deleted while the service runs keeps taking
writes — into the unlinked inode, all lost at the next start: :class:`FileWatch` holds a
descriptor of the file and sees its link count drop to 0 (``st_nlink``), or the path now naming
another file. :class:`StorageWatch` runs both once a second on a thread of its own.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger("lightwell")

STALL_S = 5.0
MIN_CYCLES = 10  # cycles the loop must advance meanwhile for a flat count to be a stall


@dataclass
class StallWatch:
    """``written`` flat for ``stall_s`` while the loop advanced ``min_cycles`` and produces
    data (a camera online or a light): "stalled"; growing again: "resumed"."""

    stall_s: float = STALL_S
    min_cycles: int = MIN_CYCLES
    _written: int = -1
    _grew_at_s: float = 0.0
    _cycle_at_growth: int = 0
    stalled: bool = False

    def observe(self, now_s: float, cycle: int, written: int,
                producing: bool) -> str | None:
        if written != self._written or cycle < self._cycle_at_growth:  # (a restarted worker
            self._written, self._grew_at_s, self._cycle_at_growth = written, now_s, cycle
            if self.stalled:                                            # counts from 0)
                self.stalled = False
                return "resumed"
            return None
        if (not self.stalled and producing and now_s - self._grew_at_s >= self.stall_s
                and cycle - self._cycle_at_growth >= self.min_cycles):
            self.stalled = True
            return "stalled"
        return None


class FileWatch:
    """A SQLite database file, held open: ``check()`` says why it is not the one in use any
    more (deleted: its link count is 0; replaced: the path names another file), or None."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_RDONLY)
        st = os.fstat(self._fd)
        self._id = (st.st_dev, st.st_ino)

    def check(self) -> str | None:
        if os.fstat(self._fd).st_nlink == 0:
            return f"the database file {self.path} was deleted while in use"
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return f"the database file {self.path} is gone"
        if (st.st_dev, st.st_ino) != self._id:
            return f"the database file {self.path} was replaced by another file"
        return None

    def close(self) -> None:
        with contextlib.suppress(OSError):
            os.close(self._fd)


Report = Callable[[str, str, str], None]  # (level, kind, message)


class StorageWatch:
    """Both checks every ``period_s`` on a daemon thread; ``alarm`` and ``database_lost`` say
    what is wrong now (None: nothing), and ``report`` gets one event per change."""

    def __init__(self, db_file: Path | None, written: Callable[[], int],
                 progress: Callable[[], tuple[int, bool]], report: Report, *,
                 period_s: float = 1.0, stall_s: float = STALL_S) -> None:
        self.files = FileWatch(db_file) if db_file is not None and db_file.exists() else None
        self.stall = StallWatch(stall_s)
        self.written, self.progress, self.report = written, progress, report
        self.period_s = period_s
        self.alarm: str | None = None
        self.database_lost: str | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="storage-watch", daemon=True)

    def start(self) -> StorageWatch:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)
        if self.files is not None:
            self.files.close()

    def _run(self) -> None:
        while not self._stop.wait(self.period_s):
            try:
                self.check_once(time.monotonic())
            except Exception:  # the watch must outlive anything odd it meets
                log.exception("storage watch failed")

    def check_once(self, now_s: float) -> None:
        cycle, producing = self.progress()
        written = self.written()
        change = self.stall.observe(now_s, cycle, written, producing)
        if change == "stalled":
            self.alarm = (f"nothing written for {self.stall.stall_s:g} s while the loop ran "
                          f"(written stays at {written})")
            self.report("error", "storage-stalled", f"recording stopped: {self.alarm}")
        elif change == "resumed":
            self.alarm = None
            self.report("info", "storage-resumed", f"recording resumed (written {written})")
        if self.files is not None and self.database_lost is None:
            lost = self.files.check()
            if lost is not None:
                self.database_lost = lost
                self.report("error", "database-deleted", f"{lost}: what is written now is "
                            "lost at the next start; restart the service")
