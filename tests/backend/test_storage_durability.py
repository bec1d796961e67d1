"""kill -9 during a run: the file is sound, the run is marked aborted, and nothing older than
1 s before the kill is missing.

A child process plays the service: it starts a run and puts 4 cameras × 30 Hz camera samples and
30 Hz light samples through a default BatchWriter, appending each put's frame number and time to
a side file with unbuffered writes (which survive SIGKILL: they are in the kernel already).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from sqlalchemy import select

from lightwell.backend.storage import (
    CameraSampleRow,
    LightSampleRow,
    create_db,
    get_run,
    integrity_ok,
    mark_interrupted_runs_aborted,
    open_database,
)

ROOT = Path(__file__).resolve().parents[2]

CHILD = r"""
import os, sys, time
from lightwell.backend.storage import (
    BatchWriter,
    CameraSampleRow,
    LightSampleRow,
    open_database,
    start_run,
)

db_path, log_path = sys.argv[1], sys.argv[2]
engine = open_database(f"sqlite:///{db_path}").engine
run = start_run(engine, "durability", "pid-consensus", 64.0, {"cameras": 4}, {})
writer = BatchWriter(engine)  # the service's defaults
log = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
os.write(log, f"run {run.id}\n".encode())
period_s = 1 / 30
next_s = time.monotonic()
i = 0
while True:
    t = time.time()
    for c in range(4):
        writer.put(CameraSampleRow(run_id=run.id, t_s=t, camera_id=f"cam{c}", sequence=i,
                                brightness=64.0, exposure_us=1500.0, gain_db=3.0))
    writer.put(LightSampleRow(run_id=run.id, t_s=t, duty=0.4))
    os.write(log, f"{i} {t!r}\n".encode())
    i += 1
    next_s += period_s
    time.sleep(max(0.0, next_s - time.monotonic()))
"""


def _read_log(path: Path) -> tuple[int | None, list[tuple[int, float]]]:
    run_id, puts = None, []
    if not path.exists():
        return run_id, puts
    for line in path.read_text().splitlines():
        parts = line.split()
        if len(parts) != 2:
            continue  # a line cut by the kill
        if parts[0] == "run":
            run_id = int(parts[1])
        else:
            puts.append((int(parts[0]), float(parts[1])))
    return run_id, puts


def test_sigkill_during_a_run_loses_at_most_the_last_second(tmp_path: Path) -> None:
    db, log = tmp_path / "data" / "lw.db", tmp_path / "puts.log"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(db), str(log)], cwd=ROOT, env=env,
                             stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while True:  # bounded polling: wait until the child has recorded 3 s of samples
            assert child.poll() is None, child.stderr.read().decode()
            _, puts = _read_log(log)
            if len(puts) > 1 and puts[-1][1] - puts[0][1] >= 3.0:
                break
            assert time.monotonic() < deadline, "child did not produce samples in time"
            time.sleep(0.05)
        kill_time = time.time()
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        child.stderr.close()
    assert child.returncode == -signal.SIGKILL

    run_id, puts = _read_log(log)
    assert run_id is not None
    must_have = {i for i, t in puts if t <= kill_time - 1.0}
    assert len(must_have) >= 50  # the check is about something

    engine = create_db(f"sqlite:///{db}")
    assert integrity_ok(engine)
    assert mark_interrupted_runs_aborted(engine) == [run_id]
    run = get_run(engine, run_id)
    assert run is not None and run.status == "aborted" and run.ended_at is not None
    with engine.connect() as conn:
        for c in range(4):
            stored = set(conn.execute(select(CameraSampleRow.sequence).where(
                CameraSampleRow.run_id == run_id,
                CameraSampleRow.camera_id == f"cam{c}")).scalars())
            missing = must_have - stored
            assert not missing, f"cam{c}: {len(missing)} samples older than 1 s lost"
        light_t = set(conn.execute(select(LightSampleRow.t_s)
                                   .where(LightSampleRow.run_id == run_id)).scalars())
        last_ts = conn.execute(select(CameraSampleRow.ts_utc)
                               .where(CameraSampleRow.run_id == run_id)
                               .order_by(CameraSampleRow.t_s.desc()).limit(1)).scalar()
    assert {t for _, t in puts if t <= kill_time - 1.0} <= light_t
    assert run.ended_at >= last_ts.replace(tzinfo=run.ended_at.tzinfo)
    assert run.ended_at.timestamp() <= kill_time + 1.0
    engine.dispose()
    # and the service's own start-up path sees nothing left to repair
    assert open_database(f"sqlite:///{db}").aborted_run_ids == []
