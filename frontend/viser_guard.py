"""viser's own port closed to everyone but the relay: a per-start secret, checked on every
connection.

viser (1.x) serves its client and its WebSocket from one ``websockets`` server on 127.0.0.1 with
no authentication, so any local user, or any container sharing the host's network, could drive
the robot through it without the API token. :func:`guard_viser` makes a random secret and has
that server refuse, at the opening handshake (HTTP 403, nothing served, no WebSocket accepted),
every request that does not carry it in the ``X-Lightwell-Relay`` header — which only the relay
(``backend/api/relay.py``) sends, from inside the API process.

viser offers no hook for this: the check wraps the ``process_request`` of the
``websockets.asyncio.server.Server`` listening on viser's port (the hook ``websockets`` calls
for each handshake; viser serves its files from it). A connection that could have opened in the
instant between viser binding and the guard is closed, and a backstop on viser's connect
callbacks refuses any connection whose handshake lacked the secret before a single message of
it is handled. If the server cannot be found (another viser or websockets), the dashboard does
not start: fail closed.
"""

from __future__ import annotations

import gc
import hmac
import http
import secrets
from typing import Any

import viser
import websockets.asyncio.server

from lightwell.backend.api.relay import RELAY_SECRET_HEADER


class GuardError(RuntimeError):
    """viser's listener could not be guarded; the dashboard must not run."""


def _listener(port: int) -> websockets.asyncio.server.Server:
    found = [o for o in gc.get_objects()
             if isinstance(o, websockets.asyncio.server.Server)
             and any(s.getsockname()[1] == port for s in (o.sockets or ()))]
    if len(found) != 1:
        raise GuardError(f"viser's websockets server on port {port} not found "
                         f"({len(found)} candidates): the dashboard cannot be guarded")
    return found[0]


def _presented(request: Any) -> str:
    return request.headers.get(RELAY_SECRET_HEADER, "") if request is not None else ""


def guard_viser(server: viser.ViserServer) -> str:
    """Refuse every connection to ``server`` without the returned secret (see above)."""
    secret = secrets.token_urlsafe(32)
    expected = secret.encode()

    def carries_secret(request: Any) -> bool:
        return hmac.compare_digest(_presented(request).encode(), expected)

    listener = _listener(server.get_port())
    serve_files = listener.process_request

    def check(connection: Any, request: Any) -> Any:
        if not carries_secret(request):
            return connection.respond(http.HTTPStatus.FORBIDDEN, "forbidden\n")
        return serve_files(connection, request) if serve_files is not None else None

    listener.process_request = check
    websock = server._websock_server  # viser's infra server: its live raw connections

    async def backstop(conn: Any) -> None:
        raw = websock._live_connections.get(conn.client_id)
        if raw is None or not carries_secret(raw.request):
            websock._client_state_from_id.pop(conn.client_id, None)
            websock._live_connections.pop(conn.client_id, None)
            if raw is not None:
                await raw.close(1008, "forbidden")
            # raising ends viser's handler before its message consumer starts
            raise PermissionError("viser connection without the relay's secret")

    websock.on_client_connect(backstop)
    websock.disconnect_all_clients()  # anything that connected before the guard stood
    return secret
