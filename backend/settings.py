"""Service settings from ``LIGHTWELL_*`` environment variables (pydantic-settings)."""

from __future__ import annotations

import ipaddress
import json
from pathlib import Path
from typing import Annotated

from pydantic import AliasChoices, Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="LIGHTWELL_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=1, le=65535)
    data_dir: Path = Path("./data")
    database_url: str | None = Field(
        None, validation_alias=AliasChoices("LIGHTWELL_DATABASE_URL", "DATABASE_URL"),
        description="any SQLAlchemy URL; default: SQLite in data_dir",
    )
    api_token: SecretStr | None = None
    rig: Path | None = Field(None, description="rig TOML file; default: the simulated rig")
    viser_port: int = Field(0, ge=0, le=65535, description="internal viser port; 0: any free")
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="closed by default; comma-separated or a JSON list of http(s) origins")
    heartbeat_timeout_s: float = Field(1.0, gt=0, le=60)
    dashboard: bool = True
    retention_idle_s: float = Field(
        900.0, ge=0, description="samples outside any run are kept this long (s)")
    retention_run_days: float | None = Field(
        None, gt=0, description="samples of runs are kept this long (days); unset: kept")

    @field_validator("database_url", "rig", "retention_run_days", mode="before")
    @classmethod
    def _empty_is_unset(cls, value: object) -> object:
        return None if value == "" else value

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _origins(cls, value: object) -> object:
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                try:
                    value = json.loads(text)
                except json.JSONDecodeError:
                    raise ValueError(f"not a JSON list: {value!r}") from None
            else:
                value = [o.strip() for o in text.split(",") if o.strip()]
        if isinstance(value, list):
            for origin in value:
                if not isinstance(origin, str) or not (
                        origin == "*" or origin.startswith(("http://", "https://"))):
                    raise ValueError(f"not an http(s) origin: {origin!r}")
        return value

    @field_validator("host")
    @classmethod
    def _host(cls, value: str) -> str:
        if value in ("localhost",):
            return value
        try:
            ipaddress.ip_address(value)
        except ValueError:
            raise ValueError(f"host: not an IP address: {value!r}") from None
        return value

    @property
    def loopback(self) -> bool:
        return self.host == "localhost" or ipaddress.ip_address(self.host).is_loopback

    def url(self) -> str:
        if self.database_url:
            return self.database_url
        return f"sqlite:///{(self.data_dir / 'lightwell.db').resolve()}"
