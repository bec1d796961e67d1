"""``POST /api/v1/cameras/{camera_id}/capture-scene`` against a running service (real worker
process, real SQLite file): the worker captures between control cycles, writes the map and its
sidecar into the data directory and reports an event; one capture at a time; a camera that fails
is reported and leaves no file; the loop carries on."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from lightwell.backend.api.app import create_app
from lightwell.hardware.sim.scene_hdr import load_radiance
from lightwell.hardware.sim.scene_sidecar import read_sidecar
from tests.backend.service_fixture import small_rig, start_service, wait_for
from tests.backend.sim_faults import inject_camera_fault

LOCAL = "http://127.0.0.1"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    data_dir = tmp_path_factory.mktemp("scene-api")
    service = start_service(data_dir, rig=small_rig(2, "well-lit"))
    with TestClient(create_app(service), base_url=LOCAL) as c:
        c.service = service
        c.data_dir = data_dir
        yield c


def _outcome(client, file_name):
    def find():
        for e in client.get("/api/v1/events", params={"limit": 200}).json():
            if e["kind"] in ("scene-captured", "scene-capture-failed") and \
                    (e.get("data") or {}).get("file") == file_name:
                return e
        return None

    return wait_for(find, timeout_s=60, what=f"the outcome of the capture of {file_name}")


def test_capture_writes_the_map_and_its_sidecar_and_reports_it(client):
    r = client.post("/api/v1/cameras/cam1/capture-scene", json={"format": "hdr"})
    assert r.status_code == 202, r.text
    body = r.json()
    assert body["file"].startswith("scenes/cam1-") and body["file"].endswith(".hdr")
    assert body["sidecar"] == body["file"] + ".json"
    assert "recovered" in body["detail"]  # no response calibration yet
    busy = client.post("/api/v1/cameras/cam0/capture-scene")
    assert busy.status_code == 409 and "scene capture is running" in busy.json()["detail"]
    event = _outcome(client, body["file"].split("/")[-1])
    assert event["kind"] == "scene-captured", event
    assert event["data"]["camera_id"] == "cam1" and event["data"]["exposures"] == 13
    path = client.data_dir / body["file"]
    assert load_radiance(path).shape == (138, 200, 3)
    meta = read_sidecar(path)
    assert meta["projection"] == "planar" and (meta["width"], meta["height"]) == (200, 138)
    assert meta["response"]["source"] == "recovered" and meta["rig"] == "sim-default"
    assert meta["hfov_deg"] == 70.0 and meta["yaw_deg"] == 135.0
    # the loop carries on, with the camera back under control
    cycle = client.get("/api/v1/status").json()["cycle"]
    wait_for(lambda: client.get("/api/v1/status").json()["cycle"] > cycle + 5,
             what="more cycles after the capture")
    assert client.get("/api/v1/cameras/cam1").json()["online"]
    worker = client.get("/api/v1/status").json()["worker"]
    assert worker["restarts"] == 0 and worker["rejected_commands"] == 0  # no stale heartbeat


def test_with_a_calibrated_response_the_capture_uses_it(client):
    r = client.post("/api/v1/calibrations/capture", json={"camera_id": "cam0",
                                                          "kind": "response"})
    assert r.status_code == 202
    cal = wait_for(lambda: client.get("/api/v1/calibrations",
                                      params={"camera_id": "cam0", "kind": "response"}).json(),
                   timeout_s=60, what="a response calibration")[0]
    r = client.post("/api/v1/cameras/cam0/capture-scene", json={"format": "exr",
                                                                "step_stops": 2.0})
    assert r.status_code == 202, r.text
    assert "calibrated response" in r.json()["detail"]
    event = _outcome(client, r.json()["file"].split("/")[-1])
    assert event["kind"] == "scene-captured", event
    meta = read_sidecar(client.data_dir / r.json()["file"])
    assert meta["response"] == {"source": "calibration", "channels": ["y"],
                                "calibration_id": cal["id"]}
    assert len(meta["bracket"]) == 7


def test_a_failing_camera_is_reported_and_leaves_no_file(client):
    inject_camera_fault(client.service, "cam0", "disconnected")
    try:
        r = client.post("/api/v1/cameras/cam0/capture-scene")
        assert r.status_code == 202, r.text
        name = r.json()["file"].split("/")[-1]
        event = _outcome(client, name)
    finally:
        inject_camera_fault(client.service, "cam0", None)
    assert event["kind"] == "scene-capture-failed" and event["level"] == "error"
    assert "disconnected" in event["message"]
    assert not (client.data_dir / r.json()["file"]).exists()
    assert not list((client.data_dir / "scenes").glob(".*tmp*"))


def test_bad_requests(client):
    assert client.post("/api/v1/cameras/cam9/capture-scene").status_code == 404
    for body in ({"format": "png"}, {"step_stops": 0.1}, {"bogus": 1}):
        assert client.post("/api/v1/cameras/cam0/capture-scene", json=body).status_code == 422
    assert client.get("/api/v1/status").json()["worker"]["restarts"] == 0
