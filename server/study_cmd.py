"""``hri-console study …``: operator studies from the command line: ``check`` a study
file, ``simulate`` a study with simulated participants, ``report`` on its results."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from server.cli_output import err, out
from server.errors import ConsoleError
from server.study import Study, StudyFileError, load_study

__all__ = ["study_app"]

study_app = typer.Typer(
    help="Operator studies: check a study file, simulate it, report on it.",
    no_args_is_help=True,
)


@study_app.command("check")
def study_check(
    files: Annotated[list[Path], typer.Argument(help="Study files (.toml) to validate.")],
) -> None:
    """Validate study files: every fault with file, line and field; a summary when good."""
    bad = 0
    for path in files:
        try:
            study = load_study(path)
        except StudyFileError as error:
            bad += 1
            count = len(error.problems)
            err.print(
                f"[bold red]✗[/] {escape(str(path))}: {count} problem{'s' if count != 1 else ''}",
                highlight=False,
            )
            for problem in error.problems:
                err.print(f"  {problem.describe(str(path))}", highlight=False, markup=False)
            continue
        _summary(study)
    if bad:
        raise typer.Exit(1)


def _summary(study: Study) -> None:
    spec = study.spec
    out.print(
        f"[green]✓[/] {escape(study.source)}: study {study.name!r}, seed {study.seed}, "
        f"{study.participants} participants, SHA-256 {study.sha256[:16]}…",
        highlight=False,
    )
    out.print("conditions:")
    for c in study.conditions:
        w = c.weights
        asks = ", ".join(k.value for k in sorted(c.ask, key=lambda k: k.value)) or "nothing"
        out.print(
            f"  {c.name}: {c.mode.value}, {c.time_limit_s:g} s, weights w_l {w.w_l:g} "
            f"w_p {w.w_p:g} w_q {w.w_q:g}, asks {asks}",
            highlight=False,
            markup=False,
        )
    scenes = ", ".join(
        f"{s.name} ({'shipped' if s.source == s.name else s.source}, start {s.start})"
        for s in study.scenes
    )
    out.print(f"scenes: {scenes}", highlight=False, markup=False)
    if study.practice is not None:
        p = study.practice
        out.print(
            f"practice: {p.condition.name} on scene {p.scene.name}, {p.time_limit_s:g} s",
            highlight=False,
            markup=False,
        )
    design = study.design
    out.print(
        f"design: conditions {design.order}, scenes {design.scene_order}: "
        f"{len(design.sequences)} sequences",
        highlight=False,
        markup=False,
    )
    for seq in design.sequences:
        out.print(f"  {seq.index + 1:>3}  {seq.label()}", highlight=False, markup=False)
    relocation = spec.relocation
    if relocation.enabled:
        checked = 1 if relocation.layouts == "shared" else study.participants
        out.print(
            f"relocation: on, layouts {relocation.layouts}, distance tolerance "
            f"{relocation.distance_tolerance}; layouts built for {checked} participant slot(s)",
            highlight=False,
            markup=False,
        )
    else:
        out.print("relocation: off", highlight=False, markup=False)
    q = spec.questionnaires
    out.print(
        f"questionnaires: after each trial {', '.join(q.per_trial) or 'none'}; "
        f"once per participant {', '.join(q.per_participant) or 'none'}",
        highlight=False,
        markup=False,
    )
    for warning in study.warnings:
        out.print(f"[yellow]warning:[/] {escape(warning)}", highlight=False)


def _load(path: Path) -> Study:
    """The study at ``path``, or its problems printed and exit 1."""
    try:
        return load_study(path)
    except StudyFileError as error:
        err.print(f"[bold red]✗[/] {escape(str(path))}: not a valid study file", highlight=False)
        for problem in error.problems:
            err.print(f"  {problem.describe(str(path))}", highlight=False, markup=False)
        raise typer.Exit(1) from None


def _failed(error: object) -> typer.Exit:
    err.print(f"[bold red]error:[/] {escape(str(error))}", highlight=False)
    return typer.Exit(1)


MeasureOption = Annotated[
    list[str] | None,
    typer.Option(
        "--measure",
        help="A measure to analyse (repeat it; Holm corrects across them). Default: the "
        "paper's four: victims_found, explored_percent, collisions, total_time_s.",
    ),
]


@study_app.command("report")
def study_report(
    study_file: Annotated[Path, typer.Argument(help="The study file (.toml) the results are of.")],
    out_dir: Annotated[Path, typer.Option("--out", help="Folder of the report (index.html).")],
    database: Annotated[
        Path | None,
        typer.Option(
            help="The console's session database the study ran in (serve --database): report "
            "the trials people ran at the experimenter's page."
        ),
    ] = None,
    results: Annotated[
        Path | None,
        typer.Option(help="A simulation's run.json (default without --database: OUT/run.json)."),
    ] = None,
    measure: MeasureOption = None,
) -> None:
    """Write the study report: per-participant table, charts, paired tests, questionnaires,
    tidy CSVs. From the console's database (--database) or a simulation (run.json)."""
    from server.study.report import PRIMARY_MEASURES, write_report
    from server.study.results import ResultsError
    from server.study.results_store import results_from_store
    from server.study.simulate_record import SimulationRecord, results_from_record

    study = _load(study_file)
    if database is not None and results is not None:
        raise _failed("give --database (a study people ran) or --results (a simulation), not both")
    try:
        if database is not None:
            data = results_from_store(database, study.name)
            if data.study_sha256 != study.sha256:
                raise ResultsError(
                    f"{database} holds study {study.name!r} loaded from a file with SHA-256 "
                    f"{data.study_sha256[:12]}…, but {study.source} has SHA-256 "
                    f"{study.sha256[:12]}…: give the study file as it was loaded (the "
                    "experimenter's page shows its text)"
                )
        else:
            record_path = results if results is not None else out_dir / "run.json"
            record = SimulationRecord.load(record_path)
            data = results_from_record(study, record, record_path)
        report = write_report(data, out_dir, measures=measure or PRIMARY_MEASURES)
    except (ConsoleError, OSError) as error:
        raise _failed(error) from None
    _print_report(report, out_dir)


@study_app.command("simulate")
def study_simulate(
    study_file: Annotated[Path, typer.Argument(help="The study file (.toml) to simulate.")],
    participants: Annotated[
        int | None,
        typer.Option(min=2, max=1000, help="Simulated participants (default: the study's)."),
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the operators and robots.")] = 0,
    database: Annotated[
        Path | None,
        typer.Option(
            help="SQLite file the trials are recorded into (default: OUT/simulation.sqlite)."
        ),
    ] = None,
    out_dir: Annotated[
        Path | None,
        typer.Option(
            "--out", help="Folder of the run and its report (default: ./STUDY-simulated)."
        ),
    ] = None,
    measure: MeasureOption = None,
) -> None:
    """Run the whole study with simulated operators through the real runtime at full speed,
    record every trial, then write the report (it says that its participants are simulated)."""
    from server.study.report import PRIMARY_MEASURES, write_report
    from server.study.simulate import SimulationPlan, simulate_study
    from server.study.simulate_record import results_from_record

    study = _load(study_file)
    folder = out_dir if out_dir is not None else Path(f"{study.name}-simulated")
    count = participants if participants is not None else study.participants
    plan = SimulationPlan(
        participants=count,
        seed=seed,
        database=database if database is not None else folder / "simulation.sqlite",
        out=folder,
    )
    trials = count * len(study.design.sequences[0].conditions)
    out.print(
        f"Simulating study {study.name!r}: {count} simulated participants, {trials} trials, "
        f"seed {seed}, recording into {plan.database}",
        highlight=False,
        markup=False,
    )
    try:
        with Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=err,
            transient=True,
        ) as progress:
            task = progress.add_task("trials", total=trials)

            def advance(participant: str, trial: object, run: object) -> None:
                name = getattr(getattr(trial, "condition", None), "name", "")
                if run is None:
                    progress.update(task, description=f"{participant} {name}")
                else:
                    progress.update(task, advance=1)

            record = asyncio.run(simulate_study(study, plan, progress=advance))
        data = results_from_record(study, record, folder / "run.json")
        report = write_report(data, folder, measures=measure or PRIMARY_MEASURES)
    except (ConsoleError, OSError) as error:
        raise _failed(error) from None
    for note in record.notes:
        out.print(f"[yellow]note:[/] {escape(note)}", highlight=False)
    _print_report(report, folder)


def _print_report(report: object, folder: Path) -> None:
    from rich.table import Table

    from server.study.report import Report
    from server.study.report_html import TITLES, number, p_text

    assert isinstance(report, Report)
    first, second = report.conditions
    simulated = " (SIMULATED participants)" if report.results.simulated else ""
    table = Table(title=f"{report.results.study}: {second} − {first}{simulated}")
    for column in ("measure", f"mean {first}", f"mean {second}", "test", "p", "Holm p", "d_z"):
        table.add_column(column, justify="left" if column in ("measure", "test") else "right")
    for a in report.analyses:
        table.add_row(
            TITLES.get(a.measure, a.measure),
            number(a.mean_first, 4),
            number(a.mean_second, 4),
            "paired t" if a.chosen == "t_test" else "exact Wilcoxon",
            p_text(a.p_value),
            p_text(a.p_holm),
            number(a.d_z, 3),
        )
    out.print(table)
    for line in report.excluded:
        out.print(f"[yellow]excluded:[/] {escape(line)}", highlight=False)
    out.print(f"Report: {folder / 'index.html'}", highlight=False, markup=False)
