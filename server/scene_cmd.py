"""``hri-console scene …`` and ``hri-console sim …``: scene files (generate, check, show) and
the simulator on its own (a demo tour that writes what every sensor sees)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from server.cli_output import err, fail, out
from sim import SceneFormatError, SimError, load_scene, resolve_scene

__all__ = ["scene_app", "sim_app"]

scene_app = typer.Typer(help="Scene files: generate, check, show.", no_args_is_help=True)
sim_app = typer.Typer(help="The simulator on its own.", no_args_is_help=True)

SceneArg = Annotated[
    str, typer.Option("--scene", help="A shipped scene (A, B, C) or a scene file's path.")
]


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
    heat: Annotated[
        str,
        typer.Option(
            help="plain (the shipped scenes' heat) or mixed: warm objects in the human band, "
            "cooled and partly buried victims, a real sensor (docs/scenes.md)."
        ),
    ] = "plain",
) -> None:
    """Write random training scenes with the paper's properties (seeded, reproducible)."""
    from sim import GeneratorConfig, generate_scenes

    width, height = _size(size)
    try:
        config = GeneratorConfig(heat=heat)
        paths = generate_scenes(
            out_dir, count=count, width=width, height=height, seed=seed, config=config
        )
    except (ValueError, SimError) as error:
        raise fail(error) from None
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
        raise fail(error) from None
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
        raise fail(error) from None
    out.print(f"Wrote {sum(len(s.files) for s in stops)} PNGs to {out_dir}/")
