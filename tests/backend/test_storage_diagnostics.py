"""Controller diagnostics (GP fits, PID components) stored and read back by time range."""

import pytest

from lightwell.backend import storage


def test_diagnostics_round_trip_with_filters(tmp_path):
    engine = storage.open_database(f"sqlite:///{tmp_path / 'd.db'}").engine
    run = storage.start_run(engine, "r", "bracketing", None, {}, {})
    fit = {"fits": {"cam0": {"x": [1.0, 2.0], "y": [0.5, 0.7], "chosen_us": 1500.0}}}
    with storage.BatchWriter(engine) as w:
        for i in range(5):
            w.put_row(storage.DiagnosticRow, {"run_id": run.id, "t_s": float(i),
                                           "mode": "bracketing", "data": fit})
        assert w.flush()
    rows = storage.diagnostics(engine, run_id=run.id, t_start_s=1.0, t_end_s=3.0)
    assert [r["t_s"] for r in rows] == [1.0, 2.0, 3.0]
    assert rows[0]["data"]["fits"]["cam0"]["chosen_us"] == 1500.0
    assert storage.schema_version(engine) >= 4
    with pytest.raises(ValueError, match="t_end_s"):
        storage.diagnostics(engine, t_start_s=3.0, t_end_s=1.0)
