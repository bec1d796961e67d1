"""Cameras: list, detail, latest thumbnail."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Path, Response, status

from lightwell.backend.api.deps import ServiceDep
from lightwell.backend.api.schemas import CameraOut

router = APIRouter(tags=["cameras"])
CameraId = Path(min_length=1, max_length=64)


def _camera(service: ServiceDep, camera_id: str) -> CameraOut:
    entry = next((c for c in service.rig.cameras if c.id == camera_id), None)
    if entry is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no camera {camera_id!r}")
    st = service.hub.status
    last = service.hub.latest_camera.get(camera_id)
    online = bool(st and st.cameras_online.get(camera_id))
    return CameraOut(
        id=camera_id, backend=entry.backend, online=online,
        converged=bool(st and st.converged.get(camera_id)),
        master=camera_id in (service.state.masters or service.rig.camera_ids),
        exposure_us=last.exposure_us if last and last.online else None,
        gain_db=last.gain_db if last and last.online else None,
        brightness=last.brightness if last and last.online else None,
        bracket_level=last.bracket_level if last and last.online else None)


@router.get("/cameras", response_model=list[CameraOut])
def list_cameras(service: ServiceDep) -> list[CameraOut]:
    return [_camera(service, c) for c in service.rig.camera_ids]


@router.get("/cameras/{camera_id}", response_model=CameraOut, responses={404: {}})
def get_camera(service: ServiceDep, camera_id: str = CameraId) -> CameraOut:
    return _camera(service, camera_id)


@router.get("/cameras/{camera_id}/thumbnail", response_class=Response,
            responses={200: {"content": {"image/jpeg": {}}}, 404: {}})
def thumbnail(service: ServiceDep, camera_id: str = CameraId) -> Response:
    _camera(service, camera_id)
    thumb = service.hub.thumbnails.get(camera_id)
    if thumb is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no thumbnail from {camera_id} yet")
    return Response(thumb.jpeg, media_type="image/jpeg",
                    headers={"X-Exposure-Us": f"{thumb.exposure_us:.1f}",
                             "X-Gain-Db": f"{thumb.gain_db:.2f}", "Cache-Control": "no-store"})
