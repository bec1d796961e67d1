"""/docs and /redoc work with no internet: every asset they load is served by the app."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

from lightwell.backend.api.app import create_app
from tests.backend.service_fixture import start_service

LOCAL = "http://127.0.0.1"  # a Host the service answers to (TestClient's is 'testserver')


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    service = start_service(tmp_path_factory.mktemp("docs"))
    with TestClient(create_app(service), base_url=LOCAL) as c:
        yield c


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_docs_reference_no_external_host_and_every_asset_is_served(client, page):
    html = client.get(page)
    assert html.status_code == 200
    urls = re.findall(r"""(?:src|href)\s*=\s*["']([^"']+)["']""", html.text)
    urls += re.findall(r"""url:\s*["']([^"']+)["']""", html.text)
    urls += re.findall(r"""spec-url=["']([^"']+)["']""", html.text)
    assert urls, html.text
    external = re.findall(r"https?://[^\s\"'<>]+", html.text)
    assert external == [], external
    for url in urls:
        got = client.get(url)
        assert got.status_code == 200, url
        assert len(got.content) > 100, url
