"""The composition root: every ``hri-console`` command, wiring the packages together."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from robot_bridge.commands import robot_check, robot_emulator
from server.deliberation.policy import PolicyError
from server.errors import ConsoleError
from server.evaluate_cmd import evaluate
from server.train_cmd import train_command
from sim import SceneFormatError, SimError, load_scene, resolve_scene

app = typer.Typer(
    name="hri-console",
    help="The USAR HRI console: a semi-autonomous rescue robot, its simulator and its operator.",
    no_args_is_help=True,
    add_completion=False,
)
scene_app = typer.Typer(help="Scene files: generate, check, show.", no_args_is_help=True)
sim_app = typer.Typer(help="The simulator on its own.", no_args_is_help=True)
app.add_typer(scene_app, name="scene")
app.add_typer(sim_app, name="sim")
app.command("robot-emulator")(robot_emulator)
app.command("robot-check")(robot_check)
app.command("evaluate")(evaluate)
app.command("train")(train_command)

# soft_wrap: paths and error messages stay on one line, to be copied and searched.
out = Console(soft_wrap=True)
err = Console(stderr=True, soft_wrap=True)

SceneArg = Annotated[
    str, typer.Option("--scene", help="A shipped scene (A, B, C) or a scene file's path.")
]


def _fail(error: Exception, code: int = 2) -> typer.Exit:
    err.print(f"[bold red]error:[/] {error}", highlight=False)
    return typer.Exit(code)


def _size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit():
        raise typer.BadParameter(f"{text!r} is not WIDTHxHEIGHT, e.g. 20x20")
    return int(width), int(height)


@scene_app.command("generate")
def scene_generate(
    out_dir: Annotated[Path, typer.Option("--out", help="Directory for the scene files.")],
    count: Annotated[int, typer.Option(help="How many scenes.")] = 1,
    size: Annotated[str, typer.Option(help="WIDTHxHEIGHT, each 8..60.")] = "20x20",
    seed: Annotated[int, typer.Option(help="Seed of the first scene; then +1 each.")] = 0,
) -> None:
    """Write random training scenes with the paper's properties (seeded, reproducible)."""
    from sim import generate_scenes

    width, height = _size(size)
    try:
        paths = generate_scenes(out_dir, count=count, width=width, height=height, seed=seed)
    except (ValueError, SimError) as error:
        raise _fail(error) from None
    for path in paths:
        out.print(f"  {path}", highlight=False)
    out.print(f"Wrote {len(paths)} scene(s) of {width}×{height} to {out_dir}/")


@scene_app.command("check")
def scene_check(
    files: Annotated[list[Path], typer.Argument(help="Scene files to validate.")],
) -> None:
    """Validate scene files; print each one's fault with file, line and column."""
    bad = 0
    for path in files:
        try:
            scene = load_scene(path)
        except SceneFormatError as error:
            bad += 1
            err.print(f"[bold red]✗[/] {error}", highlight=False)
            continue
        out.print(
            f"[green]✓[/] {path}: scene {scene.name!r}, {scene.width}×{scene.height}, "
            f"{len(scene.starts)} starts, {len(scene.victims)} victims",
            highlight=False,
        )
    if bad:
        raise typer.Exit(1)


@scene_app.command("show")
def scene_show(scene: Annotated[str, typer.Argument(help="A, B, C or a path.")]) -> None:
    """Print a scene's grid and what a benchmark measures on it."""
    try:
        loaded = resolve_scene(scene)
    except SceneFormatError as error:
        raise _fail(error) from None
    for row in loaded.rows():
        out.print(row, highlight=False, markup=False)
    table = Table(title=f"scene {loaded.name}")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("size", f"{loaded.width} × {loaded.height} cells of {loaded.cell_m} m")
    table.add_row("starts", ", ".join(str(s) for s in loaded.starts))
    table.add_row("reachable cells", str(int(loaded.reachable.sum())))
    table.add_row("border cells to classify", str(int(loaded.border.sum())))
    table.add_row("victims", str(len(loaded.victims)))
    for kind, count in loaded.counts().items():
        table.add_row(f"  {kind.char} {kind.name.lower()}", str(count))
    out.print(table)


@sim_app.command("demo")
def sim_demo(
    scene: SceneArg = "A",
    start: Annotated[int, typer.Option(help="Index of the scene's start.")] = 0,
    out_dir: Annotated[Path, typer.Option("--out", help="Where the PNGs go.")] = Path(
        "demo-output"
    ),
    seed: Annotated[int, typer.Option(help="Seed of wheel slip and sensor noise.")] = 0,
) -> None:
    """Drive a scripted robot through a scene and write PNGs of what its sensors see."""
    from sim.demo import run_demo

    try:
        loaded = resolve_scene(scene)
        out.print(f"Touring scene [bold]{loaded.name}[/] from start {start} …")
        stops = run_demo(
            loaded,
            out_dir,
            start=start,
            seed=seed,
            on_stop=lambda s: out.print(
                f"  stop {s.index}: at {s.pose}, facing {s.facing.name.lower()} → {s.files[-1]}",
                highlight=False,
            ),
        )
    except SimError as error:
        raise _fail(error) from None
    out.print(f"Wrote {sum(len(s.files) for s in stops)} PNGs to {out_dir}/")


@app.command("serve")
def serve(
    host: Annotated[
        str | None, typer.Option(help="Bind address (default 127.0.0.1: this machine only).")
    ] = None,
    http_port: Annotated[int | None, typer.Option(help="REST and WebSocket port (8000).")] = None,
    viser_port: Annotated[int | None, typer.Option(help="The viser console's port (8080).")] = None,
    bridge: Annotated[
        str | None, typer.Option(help="sim (the simulator) or serial (a real robot).")
    ] = None,
    port: Annotated[
        str | None, typer.Option(help="The serial robot's device (with --bridge serial).")
    ] = None,
    baud: Annotated[int | None, typer.Option(help="Serial baud rate (115200).")] = None,
    scene: Annotated[
        str | None, typer.Option(help="A shipped scene (A, B, C) or a scene file (A).")
    ] = None,
    start: Annotated[int | None, typer.Option(help="Index of the scene's start (0).")] = None,
    mode: Annotated[
        str | None, typer.Option(help="teleop, semi_auto or autonomous (semi_auto).")
    ] = None,
    speed: Annotated[
        str | None, typer.Option(help="Simulator speed: a factor of real time, or max (1.0).")
    ] = None,
    database: Annotated[
        Path | None, typer.Option(help="The study recorder's SQLite file (data/console.sqlite).")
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
) -> None:
    """Run the console: REST + WebSockets (and the viser console's port); Ctrl-C stops it."""
    import pydantic

    from hri_web import ViserConsole, console_urls, pages
    from server.serve import run_server
    from server.settings import Settings

    given: dict[str, Any] = {
        "host": host,
        "http_port": http_port,
        "viser_port": viser_port,
        "bridge": bridge,
        "serial_port": port,
        "baud": baud,
        "scene": scene,
        "start": start,
        "mode": mode,
        "speed": speed,
        "database": database,
        "seed": seed,
        "brain": brain,
        "policy": policy,
        "insecure_tokens": insecure_tokens,
        "allowed_hosts": allowed_hosts,
        "tls_cert": tls_cert,
        "tls_key": tls_key,
    }
    try:
        settings = Settings(**{k: v for k, v in given.items() if v is not None})
    except pydantic.ValidationError as error:
        faults = "; ".join(
            f"--{str(e['loc'][0]).replace('_', '-')}: {e['msg']}" if e["loc"] else e["msg"]
            for e in error.errors()
        )
        raise _fail(ValueError(faults)) from None

    if settings.brain == "maxq":
        # A missing, corrupt or wrong-version policy is refused before anything starts.
        from server.policy_files import read_policy, shipped_policy

        try:
            shipped_policy() if settings.policy is None else read_policy(settings.policy)
        except PolicyError as error:
            raise _fail(error) from None

    def viser_console(runtime: Any, door: Any) -> ViserConsole:
        return ViserConsole(runtime, door)

    try:
        run_server(
            settings,
            out=out,
            err=err,
            companions=[viser_console],
            routers=[pages.router],
            viser_urls=console_urls,
        )
    except (ConsoleError, OSError, PolicyError) as error:
        raise _fail(error) from None


def main() -> None:
    """Entry point of the ``hri-console`` script."""
    app()


if __name__ == "__main__":
    main()
