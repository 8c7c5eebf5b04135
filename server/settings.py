"""The backend's settings, read once at the entry point (pydantic-settings, prefix ``HRI_``).

Every value can come from the environment (``HRI_HTTP_PORT=9000``), a ``.env`` file the
entry point names, or the command line (``hri-console serve`` passes its flags as keyword
arguments, which win). Nothing below the entry point reads the environment: the ``Settings``
object is passed down.
"""

from __future__ import annotations

import ipaddress
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "Tokens", "is_loopback", "resolve_tokens"]


class Settings(BaseSettings):
    """Everything ``hri-console serve`` can be told; defaults from ARCHITECTURE.md."""

    model_config = SettingsConfigDict(env_prefix="HRI_", extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    """Where the HTTP server binds; anything but a loopback address opens the console up."""
    http_port: int = Field(default=8000, ge=0, le=65535)
    viser_port: int = Field(default=8080, ge=0, le=65535)
    bridge: Literal["sim", "serial"] = "sim"
    serial_port: str | None = None
    """The serial robot's device path or URL (``--port``); needed with ``bridge="serial"``."""
    baud: int = Field(default=115200, gt=0)
    scene: str = "A"
    """A shipped scene (A, B, C) or a scene file's path: the simulator's world, and the extent
    of the map for a serial robot."""
    start: int = Field(default=0, ge=0)
    mode: Literal["teleop", "semi_auto", "autonomous"] = "semi_auto"
    speed: str = "1.0"
    """Simulator speed: a factor of real time (``1.0``: a move takes one second) or ``max``."""
    seed: int = 0
    cameras: bool = True
    """Whether the simulated robot renders its front and rear cameras (the console shows
    them; a serial robot's cameras are separate devices)."""
    sense_hz: float = Field(default=15.0, gt=0, le=100)
    """How often the robot's depth, IR and thermal sensors are read while it stands still
    (after every move they are read at once)."""
    video_hz: float = Field(default=15.0, ge=0, le=60)
    """How often the cameras are captured for the console, during moves too (0: no video)."""
    brain: Literal["maxq", "frontier"] = "maxq"
    """Who chooses in the controller: the MAXQ agent (the paper's), or the nearest-frontier
    baseline (no learning; what studies compare against)."""
    policy: Path | None = None
    """The MAXQ policy file (``hri-console train --out``); ``None``: the one shipped."""
    database: Path = Path("data/console.sqlite")
    """Where the study recorder writes (the recorder is built by the study package)."""

    operator_token: str | None = None
    observer_token: str | None = None
    experimenter_token: str | None = None
    allowed_origins: tuple[str, ...] = ()
    """Browser origins allowed on the WebSocket besides the console's own (same host)."""

    deadman_s: float = Field(default=0.5, gt=0)
    """Silence of the driving client after which the robot gets an explicit STOP."""
    keepalive_s: float = Field(default=0.2, gt=0)
    """How often the driving client must be heard while a step runs (told to clients)."""
    command_max_age_s: float = Field(default=0.5, gt=0)
    """A teleop command older than this when the robot is free to take it is dropped."""
    state_hz: float = Field(default=30.0, gt=0, le=200)
    """Rate of ``state`` telemetry to every viewer."""
    max_message_bytes: int = Field(default=65_536, gt=0)
    max_messages_per_s: int = Field(default=50, gt=0)

    @field_validator("speed")
    @classmethod
    def _speed_is_max_or_factor(cls, value: str) -> str:
        if value == "max":
            return value
        try:
            factor = float(value)
        except ValueError:
            raise ValueError(f"speed {value!r} is neither 'max' nor a number like 1.0") from None
        if not factor > 0:
            raise ValueError(f"speed {value!r} must be a positive factor of real time, or 'max'")
        return value

    @property
    def move_seconds(self) -> float:
        """How long one simulated move takes (0 at ``speed=max``)."""
        return 0.0 if self.speed == "max" else 1.0 / float(self.speed)

    @property
    def tokens_configured(self) -> bool:
        """Whether every role's token was given (rather than generated at start)."""
        return None not in (self.operator_token, self.observer_token, self.experimenter_token)


@dataclass(frozen=True, slots=True)
class Tokens:
    """The secret of each role; ``generated`` names the ones made up at start."""

    operator: str
    observer: str
    experimenter: str
    generated: tuple[str, ...] = ()

    def role_of(self, token: str | None) -> str | None:
        """The role whose token this is (constant-time comparison), or ``None``."""
        if not token:
            return None
        found = None
        for role in ("operator", "observer", "experimenter"):
            if secrets.compare_digest(token.encode(), getattr(self, role).encode()):
                found = role
        return found


def resolve_tokens(settings: Settings) -> Tokens:
    """The tokens of ``settings``, each one that is missing generated (as Jupyter does)."""
    generated = []
    values = {}
    for role in ("operator", "observer", "experimenter"):
        value = getattr(settings, f"{role}_token")
        if not value:
            value = secrets.token_urlsafe(18)
            generated.append(role)
        values[role] = value
    if len(set(values.values())) < 3:
        raise ValueError(
            "HRI_OPERATOR_TOKEN, HRI_OBSERVER_TOKEN and HRI_EXPERIMENTER_TOKEN must differ: "
            "a shared token would give every role the strongest one's rights"
        )
    return Tokens(**values, generated=tuple(generated))


def is_loopback(host: str) -> bool:
    """Whether binding to ``host`` keeps the console on this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
