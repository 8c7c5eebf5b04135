"""The backend's settings, read once at the entry point (pydantic-settings, prefix ``HRI_``).

Every value can come from the environment (``HRI_HTTP_PORT=9000``), a ``.env`` file the
entry point names, or the command line (``hri-console serve`` passes its flags as keyword
arguments, which win). Nothing below the entry point reads the environment: the ``Settings``
object is passed down.
"""

from __future__ import annotations

import contextlib
import dataclasses
import ipaddress
import math
import secrets
import string
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from robot_bridge.urls import parse_robot_url
from server.errors import TokenError

__all__ = [
    "MIN_TOKEN_BITS",
    "Settings",
    "Tokens",
    "is_loopback",
    "resolve_tokens",
    "token_bits",
]

MIN_TOKEN_BITS = 128
"""The least strength a token given in the environment may have (unless ``insecure_tokens``)."""


class Settings(BaseSettings):
    """Everything ``hri-console serve`` can be told; defaults from ARCHITECTURE.md."""

    model_config = SettingsConfigDict(env_prefix="HRI_", extra="forbid", frozen=True)

    host: str = "127.0.0.1"
    """Where the HTTP server binds; anything but a loopback address opens the console up."""
    http_port: int = Field(default=8000, ge=0, le=65535)
    viser_port: int = Field(default=8080, ge=0, le=65535)
    foxglove_port: int | None = Field(default=None, ge=0, le=65535)
    """Where Foxglove can watch the robot live (``server.foxglove_live``; ``None``: no
    Foxglove port). Watching only, and without a login: a loopback ``host`` only."""
    robot: str = "sim://A"
    """The robot, by URL (``robot_bridge.urls``): ``sim://A?start=0&speed=max`` (the
    simulator in a shipped scene or ``sim:///path/scene.txt``), ``loop://A`` (the serial
    emulator in-process), or a serial robot with its map: ``/dev/ttyUSB0?map=20x20&start=
    1,1,north``, ``socket://host:4000?map=…&baud=115200``."""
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
    """The SQLite file every session is recorded into (``server.recording``), created with
    its folder; one console records into a file at a time."""
    record_images_hz: float = Field(default=2.0, ge=0, le=30)
    """How often a session's sensor images (depth, thermal, points) and camera images are
    stored, per second of each stream (0: none; every event is stored regardless)."""
    record_camera_format: Literal["jpeg", "png"] = "jpeg"
    """How the recorded camera images are stored (depth and thermal are always 16-bit PNG)."""

    operator_token: str | None = None
    observer_token: str | None = None
    experimenter_token: str | None = None
    insecure_tokens: bool = False
    """Accept tokens weaker than ``MIN_TOKEN_BITS`` (with a warning at start): for a demo on
    this machine, never for a console others can reach."""
    auth_max_failures: int = Field(default=10, gt=0)
    """Wrong tokens one client address may present within ``auth_window_s``; after that its
    attempts are refused (HTTP 429, ``Retry-After``) until the window has passed."""
    auth_window_s: float = Field(default=60.0, gt=0)
    allowed_origins: tuple[str, ...] = ()
    """Browser origins allowed on the WebSocket besides the console's own (same host)."""
    allowed_hosts: Annotated[tuple[str, ...], NoDecode] = ()
    """Names the console answers to in the ``Host`` header besides the loopback names and the
    bound address (comma-separated in ``HRI_ALLOWED_HOSTS``; ``*.example.org`` matches its
    subdomains): a name a browser used that is not listed is refused, so DNS rebinding fails."""
    tls_cert: Path | None = None
    """The PEM certificate of HTTPS (with ``tls_key``): the API port then speaks TLS, and the
    gate in front of the viser port takes the same files from here."""
    tls_key: Path | None = None
    """The PEM private key of ``tls_cert``."""

    autostart: bool = False
    """Start the first trial at once (scripts, tests, demos). Otherwise the robot waits,
    WAITING FOR START, until an operator or the experimenter presses Start; every later
    session (a scene reset or switch, another robot) waits for Start in any case."""
    trial_time_limit_s: float | None = Field(default=None, gt=0, allow_inf_nan=False)
    """A trial ends itself this many seconds after Start (``None``: no limit)."""
    prompt_escalate_s: float = Field(default=20.0, gt=0, allow_inf_nan=False)
    """A prompt unanswered this many seconds flashes and tells the operators again (and
    again every as many seconds)."""
    prompt_wait: Literal["wait", "park"] = "wait"
    """While a prompt waits: ``wait``, the robot stands (the paper's hand-over; the console
    shows WAITING FOR OPERATOR and the time); ``park``, a victim or direction prompt is set
    aside and the robot goes on exploring, the answer applied when it comes (a take-over
    still waits: the robot is stuck)."""
    victim_call: Literal["paper", "learned"] = "paper"
    """Who calls a possible victim seen from next to it: ``paper``, the paper's rule on
    ``p`` (tag above 0.7, ask the operator from 0.3, dismiss below); ``learned``, the
    shipped victim-call table (``server/data/victim-slot.json``, issue 16 point 2), which
    also reads the shape of the warm region (docs/benchmarks.md, "Learning that matters")."""
    takeover_until_hand_back: bool = True
    """After accepting a take-over prompt the operator drives until they press "Hand back to
    robot" (the paper's HC branch). ``False``: their first move that goes through hands the
    driving back (the study's simulated operators, as the lab's do)."""
    into_obstacle: Literal["confirm", "refuse", "allow"] = "confirm"
    """An operator's forward move into a known obstacle (the cell ahead is rubble the robot
    cannot climb, a drop, a victim or the map's edge): ``confirm`` asks for a second press
    of forward within ``obstacle_confirm_s``, ``refuse`` refuses it, ``allow`` drives."""
    obstacle_confirm_s: float = Field(default=3.0, gt=0, le=30)
    """How long after a refused forward move a second press drives into the obstacle."""

    deadman_s: float = Field(default=0.5, gt=0)
    """Silence of the driving client after which the robot gets an explicit STOP."""
    keepalive_s: float = Field(default=0.2, gt=0)
    """How often the driving client must be heard while a step runs (told to clients)."""
    command_max_age_s: float = Field(default=0.5, gt=0)
    """A teleop command older than this when the robot is free to take it is dropped."""
    state_hz: float = Field(default=30.0, gt=0, le=200)
    """Rate of ``state`` telemetry to every viewer."""
    max_message_bytes: int = Field(default=65_536, gt=0)
    """The largest WebSocket frame a client may send (bigger ones close with 1009)."""
    max_messages_per_s: int = Field(default=50, gt=0)
    """Messages one WebSocket connection may send a second (over: ignored; twice: closed)."""
    max_bytes_per_s: int = Field(default=65_536, gt=0)
    """Bytes one WebSocket connection may send a second (over: ignored; twice: closed)."""
    max_messages_per_token_s: int = Field(default=200, gt=0)
    """Messages all connections presenting one token may send a second, together."""
    max_bytes_per_token_s: int = Field(default=262_144, gt=0)
    """Bytes all connections presenting one token may send a second, together."""
    max_connects_per_token_s: int = Field(default=20, gt=0)
    """WebSocket handshakes one token may make a second (more: HTTP 429, Retry-After): a
    connection closed for flooding cannot come straight back."""
    max_observer_connections: int = Field(default=100, gt=0)
    """Connections ``/ws/observer`` takes at once (more: HTTP 503, Retry-After)."""
    max_operator_connections: int = Field(default=16, gt=0)
    """Connections ``/ws/operator`` takes at once (more: HTTP 503, Retry-After)."""
    max_http_concurrency: int = Field(default=256, gt=0)
    """Connections and requests uvicorn serves at once (more: HTTP 503)."""

    @field_validator("robot")
    @classmethod
    def _robot_is_a_url(cls, value: str) -> str:
        parse_robot_url(value)  # RobotUrlError (a ValueError) names the bad part
        return value

    @field_validator("allowed_hosts", mode="before")
    @classmethod
    def _hosts_from_commas(cls, value: Any) -> Any:
        if isinstance(value, str):
            value = value.split(",")
        if not isinstance(value, list | tuple):
            return value
        hosts = []
        for part in value:
            name = str(part).strip().lower()
            if name and not _is_host_name(name):
                raise ValueError(
                    f"allowed host {part!r} is not a host name: give names like "
                    "console.example.org, *.example.org or 192.168.1.4, without scheme or port"
                )
            if name:
                hosts.append(name)
        return tuple(hosts)

    @model_validator(mode="after")
    def _tls_needs_both_files(self) -> Settings:
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError(
                "TLS needs both files: give --tls-cert CERT.pem and --tls-key KEY.pem "
                "(HRI_TLS_CERT, HRI_TLS_KEY), or neither"
            )
        for name in ("tls_cert", "tls_key"):
            path = getattr(self, name)
            if path is not None and not path.is_file():
                raise ValueError(f"{name} {str(path)!r} is not a file: give the PEM file's path")
        return self

    @property
    def tls(self) -> bool:
        """Whether the console serves HTTPS (and WSS)."""
        return self.tls_cert is not None

    @property
    def tokens_configured(self) -> bool:
        """Whether every role's token was given (rather than generated at start)."""
        return None not in (self.operator_token, self.observer_token, self.experimenter_token)


def _is_host_name(name: str) -> bool:
    if name.startswith("[") and name.endswith("]"):
        name = name[1:-1]
    with contextlib.suppress(ValueError):
        ipaddress.ip_address(name)
        return True
    labels = name.removeprefix("*.").split(".")
    allowed = set(string.ascii_lowercase + string.digits + "-_")
    return all(label and set(label) <= allowed for label in labels)


@dataclass(frozen=True, slots=True)
class Tokens:
    """The secret of each role; ``generated`` names the ones made up at start, ``weak`` the
    given ones accepted under ``insecure_tokens``."""

    operator: str
    observer: str
    experimenter: str
    generated: tuple[str, ...] = ()
    weak: tuple[str, ...] = ()

    def printable(self) -> Tokens:
        """These tokens as they may be printed: a generated one as it is (nobody else knows
        it), a given one as the name of its variable (whoever set it knows it; a log or a
        shared terminal must not)."""

        def shown(role: str) -> str:
            value: str = getattr(self, role)
            return value if role in self.generated else f"$HRI_{role.upper()}_TOKEN"

        return dataclasses.replace(
            self,
            operator=shown("operator"),
            observer=shown("observer"),
            experimenter=shown("experimenter"),
        )

    def role_of(self, token: str | None) -> str | None:
        """The role whose token this is (constant-time comparison), or ``None``."""
        if not token:
            return None
        found = None
        for role in ("operator", "observer", "experimenter"):
            if secrets.compare_digest(token.encode(), getattr(self, role).encode()):
                found = role
        return found


def token_bits(token: str) -> float:
    """An upper estimate of a token's strength: its length times the bits of a character drawn
    from the kinds of character it uses (lower case, upper case, digits, punctuation)."""
    alphabet = 0
    for kind in (string.ascii_lowercase, string.ascii_uppercase, string.digits):
        if any(c in kind for c in token):
            alphabet += len(kind)
    others = {c for c in token if c not in string.ascii_letters + string.digits}
    if others:
        alphabet += max(len(string.punctuation), len(others))
    # A token of few distinct characters ("aaaa…", "abab…") counts as drawn from few.
    alphabet = min(alphabet, len(set(token)) ** 2) if token else 0
    return len(token) * math.log2(alphabet) if alphabet > 1 else 0.0


def resolve_tokens(settings: Settings) -> Tokens:
    """The tokens of ``settings``, each one that is missing generated (as Jupyter does).

    A given token weaker than ``MIN_TOKEN_BITS`` is refused (``TokenError``) unless
    ``settings.insecure_tokens``; then ``Tokens.weak`` names it, for a warning."""
    generated = []
    values = {}
    for role in ("operator", "observer", "experimenter"):
        value = getattr(settings, f"{role}_token")
        if not value:
            value = secrets.token_urlsafe(18)  # 144 bits
            generated.append(role)
        values[role] = value
    if len(set(values.values())) < 3:
        raise TokenError(
            "HRI_OPERATOR_TOKEN, HRI_OBSERVER_TOKEN and HRI_EXPERIMENTER_TOKEN must differ: "
            "a shared token would give every role the strongest one's rights"
        )
    weak = [role for role, value in values.items() if token_bits(value) < MIN_TOKEN_BITS]
    if weak and not settings.insecure_tokens:
        named = ", ".join(
            f"HRI_{role.upper()}_TOKEN (about {token_bits(values[role]):.0f} bits)" for role in weak
        )
        raise TokenError(
            f"too weak: {named}; at least {MIN_TOKEN_BITS} bits are needed, or anyone who "
            "can reach the console may guess their way to the robot. Make a token with "
            "`python3 -c 'import secrets; print(secrets.token_urlsafe(24))'`, leave the "
            "variable unset to have one generated, or pass --insecure-tokens "
            "(HRI_INSECURE_TOKENS=1) for a demo on this machine only"
        )
    return Tokens(**values, generated=tuple(generated), weak=tuple(weak))


def is_loopback(host: str) -> bool:
    """Whether binding to ``host`` keeps the console on this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
