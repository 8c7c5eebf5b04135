"""The composition root: every ``hri-console`` command, wiring the packages together."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from hri_web.replay_cmd import replay
from server.cli_output import err, fail, out
from server.deliberation.policy import PolicyError
from server.errors import ConsoleError
from server.evaluate_cmd import evaluate
from server.robot_cmd import robot_check, robot_emulator
from server.scene_cmd import scene_app, sim_app
from server.sessions_cmd import sessions_app
from server.study_cmd import study_app
from server.sweep_cmd import sweep
from server.train_cmd import train_command

app = typer.Typer(
    name="hri-console",
    help="The USAR HRI console: a semi-autonomous rescue robot, its simulator and its operator.",
    no_args_is_help=True,
    add_completion=False,
)
app.add_typer(scene_app, name="scene")
app.add_typer(sim_app, name="sim")
app.add_typer(study_app, name="study")
app.add_typer(sessions_app, name="sessions")
app.command("robot-emulator")(robot_emulator)
app.command("robot-check")(robot_check)
app.command("evaluate")(evaluate)
app.command("train")(train_command)
app.command("replay")(replay)
app.command("sweep")(sweep)


@app.command("serve")
def serve(
    host: Annotated[
        str | None, typer.Option(help="Bind address (default 127.0.0.1: this machine only).")
    ] = None,
    http_port: Annotated[int | None, typer.Option(help="REST and WebSocket port (8000).")] = None,
    viser_port: Annotated[int | None, typer.Option(help="The viser console's port (8080).")] = None,
    foxglove_port: Annotated[
        int | None,
        typer.Option(
            help="Watch the robot live in Foxglove on this port (ws://127.0.0.1:PORT; "
            "watching only, no login: a loopback --host only)."
        ),
    ] = None,
    robot: Annotated[
        str | None,
        typer.Option(
            help="The robot, by URL: sim://A?start=0&speed=max (the simulator; sim:///path/"
            "scene.txt for a scene file), loop://A (the serial emulator in-process), or a serial "
            "robot with its map: /dev/ttyUSB0?map=20x20&start=1,1,north, socket://host:4000?"
            "map=20x20&start=1,1,north&baud=115200 (sim://A)."
        ),
    ] = None,
    mode: Annotated[
        str | None, typer.Option(help="teleop, semi_auto or autonomous (semi_auto).")
    ] = None,
    database: Annotated[
        Path | None, typer.Option(help="The study recorder's SQLite file (data/console.sqlite).")
    ] = None,
    record_images_hz: Annotated[
        float | None,
        typer.Option(
            help="Sensor and camera images stored per second of each stream, 0…30 (2; 0: "
            "none; every event is stored regardless)."
        ),
    ] = None,
    record_camera_format: Annotated[
        str | None,
        typer.Option(help="How recorded camera images are stored: jpeg or png (jpeg)."),
    ] = None,
    seed: Annotated[int | None, typer.Option(help="Seed of the simulator and controller.")] = None,
    brain: Annotated[
        str | None, typer.Option(help="The controller's chooser: maxq or frontier (maxq).")
    ] = None,
    policy: Annotated[
        Path | None, typer.Option(help="A MAXQ policy file (default: the shipped one).")
    ] = None,
    insecure_tokens: Annotated[
        bool | None,
        typer.Option(
            "--insecure-tokens",
            help="Accept HRI_*_TOKEN values under 128 bits (a demo on this machine only).",
        ),
    ] = None,
    allowed_hosts: Annotated[
        str | None,
        typer.Option(
            help="Comma-separated host names the console answers to besides loopback and the "
            "bound address (a reverse proxy's name; *.example.org for subdomains)."
        ),
    ] = None,
    tls_cert: Annotated[
        Path | None, typer.Option(help="PEM certificate: serve HTTPS/WSS (with --tls-key).")
    ] = None,
    tls_key: Annotated[Path | None, typer.Option(help="PEM private key of --tls-cert.")] = None,
    autostart: Annotated[
        bool | None,
        typer.Option(
            "--autostart",
            help="Start the first trial at once (scripts, tests, demos); by default the robot "
            "waits until an operator or the experimenter presses Start.",
        ),
    ] = None,
    trial_time_limit_s: Annotated[
        float | None,
        typer.Option(help="End each trial this many seconds after Start (default: no limit)."),
    ] = None,
    prompt_escalate_s: Annotated[
        float | None,
        typer.Option(
            help="Seconds after which an unanswered prompt flashes and notifies again (default 20)."
        ),
    ] = None,
    prompt_wait: Annotated[
        str | None,
        typer.Option(
            help="While a prompt waits: 'wait' (the robot stands, WAITING FOR OPERATOR) or "
            "'park' (a victim or direction prompt is set aside and the robot explores on; "
            "default wait)."
        ),
    ] = None,
    victim_call: Annotated[
        str | None,
        typer.Option(
            help="Who calls a possible victim seen from next to it: 'paper' (the rule on p) "
            "or 'learned' (the shipped victim-call table; default paper)."
        ),
    ] = None,
    into_obstacle: Annotated[
        str | None,
        typer.Option(
            help="An operator's forward move into a known obstacle: confirm (press forward "
            "again to drive into it), refuse or allow (confirm)."
        ),
    ] = None,
    obstacle_confirm_s: Annotated[
        float | None,
        typer.Option(help="Seconds in which a second forward press confirms (3)."),
    ] = None,
) -> None:
    """Run the console: REST + WebSockets (and the viser console's port); Ctrl-C stops it."""
    options = dict(locals())
    import pydantic

    from hri_web import ViserConsole, console_urls, pages
    from server.app import build
    from server.foxglove_live import FoxgloveLive
    from server.serve import run_server
    from server.settings import Settings

    # Each option is the Settings field of its name: a flag can be followed from here to
    # where it is used (tests/server/test_settings.py keeps them so).
    given = {name: value for name, value in options.items() if value is not None}
    try:
        settings = Settings(**given)
    except pydantic.ValidationError as error:
        faults = "; ".join(
            f"--{str(e['loc'][0]).replace('_', '-')}: {e['msg']}" if e["loc"] else e["msg"]
            for e in error.errors()
        )
        raise fail(ValueError(faults)) from None

    # The Foxglove port is bound first: a host it may not serve or a taken port is
    # refused before the robot or the database is opened.
    live = None
    if settings.foxglove_port is not None:
        try:
            live = FoxgloveLive.open(
                settings.host,
                settings.foxglove_port,
                tls_cert=settings.tls_cert,
                tls_key=settings.tls_key,
            )
        except ConsoleError as error:
            raise fail(error) from None

    def viser_console(runtime: Any, door: Any) -> ViserConsole:
        return ViserConsole(runtime, door)

    companions: list[Any] = [viser_console]
    try:
        built = build(settings)
        if live is not None:
            companions.append(live.companion)
        foxglove = {} if live is None else {"foxglove": live.url(tls=settings.tls)}

        def urls(*args: Any, **options: Any) -> dict[str, str]:
            return {**console_urls(*args, **options), **foxglove}

        run_server(
            built,
            out=out,
            err=err,
            companions=companions,
            routers=[pages.router],
            viser_urls=urls,
        )
    except (ConsoleError, OSError, PolicyError) as error:
        raise fail(error) from None
    finally:
        if live is not None:
            live.stop()


def main() -> None:
    """Entry point of the ``hri-console`` script."""
    app()


if __name__ == "__main__":
    main()
