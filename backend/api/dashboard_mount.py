"""Start the viser dashboard next to the API and relay it at ``/`` of the same port."""

from __future__ import annotations

from fastapi import FastAPI

from lightwell.backend.service import Service


def attach_dashboard(app: FastAPI, service: Service) -> None:
    from lightwell.backend.api.deps import token_ok
    from lightwell.backend.api.relay import mount_dashboard_relay
    from lightwell.backend.operator_view import OperatorView
    from lightwell.frontend.dashboard import Dashboard

    view = OperatorView(service)  # all the dashboard sees of the service
    dashboard = Dashboard(view, host="127.0.0.1", port=service.settings.viser_port)
    dashboard.start()
    view.on_close(dashboard.stop)
    settings = service.settings
    check = (None if settings.api_token is None  # loopback without a token: open there
             else lambda auth, token: token_ok(service, auth, token))
    mount_dashboard_relay(app, dashboard.port, check, relay_secret=dashboard.relay_secret,
                          session_ttl_s=settings.session_ttl_s)
