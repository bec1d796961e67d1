"""Status, liveness, readiness and Prometheus-style metrics."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse, PlainTextResponse

from lightwell.backend.api.deps import AUTH_RESPONSES, ReadDep, ServiceDep
from lightwell.backend.api.schemas import Health, Ready
from lightwell.backend.jsonsafe import json_safe

router = APIRouter(tags=["status"])


@router.get("/status", dependencies=[ReadDep], responses=AUTH_RESPONSES)
def get_status(service: ServiceDep) -> JSONResponse:
    return JSONResponse(json_safe(service.status(), as_text=False))  # NaN → null, not a 500


@router.get("/health", response_model=Health)
def health() -> Health:
    """Liveness: the API process answers."""
    return Health(status="ok")


@router.get("/ready", response_model=Ready, responses={503: {"model": Ready}})
def ready(service: ServiceDep) -> JSONResponse:
    """Readiness: the worker is alive and at least one camera delivers frames."""
    ok, detail = service.ready()
    body = Ready(ready=ok, **detail).model_dump()
    return JSONResponse(body, status_code=200 if ok else 503)


@router.get("/metrics", response_class=PlainTextResponse, dependencies=[ReadDep],
            responses=AUTH_RESPONSES)
def prometheus(service: ServiceDep) -> str:
    st = service.status()
    lines = [
        "# TYPE lightwell_cycles_total counter", f"lightwell_cycles_total {st['cycle']}",
        "# TYPE lightwell_missed_cycles_total counter",
        f"lightwell_missed_cycles_total {st['missed_cycles']}",
        "# TYPE lightwell_worker_restarts_total counter",
        f"lightwell_worker_restarts_total {st['worker']['restarts']}",
        "# TYPE lightwell_samples_written_total counter",
        f"lightwell_samples_written_total {st['storage']['written']}",
        "# TYPE lightwell_samples_dropped_total counter",
        f"lightwell_samples_dropped_total {st['storage']['dropped']}",
        "# TYPE lightwell_camera_online gauge",
    ]
    for cam, c in st["cameras"].items():
        lines.append(f'lightwell_camera_online{{camera="{cam}"}} {int(c["online"])}')
    lines.append("# TYPE lightwell_camera_brightness gauge")
    for cam, s in service.hub.latest_camera.items():
        if s.online:
            lines.append(f'lightwell_camera_brightness{{camera="{cam}"}} {s.brightness:.3f}')
    if service.hub.light_history:
        last = service.hub.light_history[-1]
        lines += ["# TYPE lightwell_light_duty gauge", f"lightwell_light_duty {last.duty:.4f}"]
        if last.power_w is not None:
            lines += ["# TYPE lightwell_light_power_watts gauge",
                      f"lightwell_light_power_watts {last.power_w:.2f}"]
    return "\n".join(lines) + "\n"
