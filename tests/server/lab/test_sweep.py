"""``hri-console sweep`` on the local executor: the sweep file, the runs (``evaluate``'s),
the JSON kept while it runs, ``--resume``, and workers killed under a running sweep.
(tests/server/lab/test_executor_ray.py runs a sweep on Ray too and compares.)"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from server.app import load_policy, scene_facts
from server.cli import app
from server.lab.evaluation import EvaluationConfig, evaluate, select_cases
from server.lab.executor import LocalExecutor
from server.lab.sweep import SweepFileError, read_sweep
from server.lab.sweep_output import SweepOutput
from server.lab.sweep_run import plan_sweep, run_sweep
from sim import load_scene
from tests.server.lab.test_evaluation import TINY

CLI = [sys.executable, "-m", "server.cli"]


def write_sweep(folder: Path, **keys: str) -> Path:
    """A sweep file over the 8 × 8 scene ``tiny`` (2 starts): frontier, seed 0, the cases
    equal and travel, 1 repeat, 300 steps at most, unless ``keys`` say otherwise."""
    (folder / "tiny.txt").write_text(TINY, encoding="utf-8")
    chosen = {
        "controllers": '["frontier"]',
        "seeds": "[0]",
        "scenes": '["tiny.txt"]',
        "cases": '["equal", "travel"]',
        "repeats": "1",
        "max_steps": "300",
        **keys,
    }
    path = folder / "sweep.toml"
    path.write_text("".join(f"{k} = {v}\n" for k, v in chosen.items() if v), encoding="utf-8")
    return path


def runs_here(path: Path) -> list[dict]:
    """The runs of the sweep file at ``path``, run one by one in this process (``evaluate``)."""
    spec = read_sweep(path)
    scenes = [load_scene(s) for s in spec.scenes]
    plan = plan_sweep(spec, scenes, ["shipped"])
    policy, _ = load_policy(None)
    runs = []
    for index, config in enumerate(plan.configs):
        units = [u for u in plan.units if u.group == index]
        chosen = policy if config.needs_policy else None
        records = evaluate(scenes, config, policy=chosen)
        runs += [plan.run_dict(u, r) for u, r in zip(units, records, strict=True)]
    return runs


def sweep(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, ["sweep", *args], terminal_width=200)
    return result.exit_code, result.output


# -- the sweep file ------------------------------------------------------------------------------
def test_keys_left_out_take_evaluates_defaults(tmp_path: Path):
    path = tmp_path / "empty.toml"
    path.write_text("# every key left out\n", encoding="utf-8")
    spec = read_sweep(path)
    assert (spec.controllers, spec.policies, spec.seeds) == (("maxq",), (None,), (0,))
    assert (spec.scenes, spec.repeats, spec.max_steps) == (("A", "B", "C"), 6, None)
    assert spec.cases == ("equal", "terrain", "neighbours", "travel")


@pytest.mark.parametrize(
    ("keys", "message"),
    [
        ({"repeat": "2"}, r"line 7: repeat: is not a sweep key; the keys are controllers, "),
        ({"controllers": '["maxq", "dqn"]'}, r"line 1: controllers: 'dqn': expected some of"),
        ({"seeds": '"4-2"'}, r"line 2: seeds: '4-2': the range '4-2' runs backwards"),
        ({"seeds": "[0, -1]"}, r"line 2: seeds: \[0, -1\]: give whole numbers ≥ 0"),
        ({"scenes": '["tiny.txt", "gone.txt"]'}, r"line 3: scenes: 'gone.txt': no such file"),
        ({"cases": '["equal", "speed"]'}, r"line 4: cases: 'speed' is not a weighting case"),
        ({"repeats": "0"}, r"line 5: repeats: 0: must be a whole number, at least 1"),
        ({"max_steps": "2.5"}, r"line 6: max_steps: 2.5: must be a whole number"),
        ({"policies": '["none.npz"]'}, r"line 7: policies: 'none.npz': no such file"),
        ({"repeats": "= 1"}, r"not valid TOML: .*line 5"),
    ],
)
def test_a_bad_sweep_file_is_refused_with_file_line_and_field(
    tmp_path: Path, keys: dict[str, str], message: str
):
    path = write_sweep(tmp_path, **keys)
    with pytest.raises(SweepFileError, match=message) as caught:
        read_sweep(path)
    assert str(caught.value).startswith(str(path))
    code, output = sweep(str(path), "--json", str(tmp_path / "out.json"))
    assert code == 2 and "error:" in output and "sweep.toml" in output
    assert not (tmp_path / "out.json").exists()  # refused before anything ran


def test_bad_options_are_refused_before_anything_runs(tmp_path: Path):
    path = write_sweep(tmp_path)
    out = tmp_path / "out.json"
    assert sweep(str(path), "--json", str(out), "--executor", "spark")[0] == 2
    assert sweep(str(path), "--json", str(out), "--ray-address", "auto")[0] == 2
    assert sweep(str(path), "--json", str(out), "--jobs", "0")[0] == 2
    out.write_text("{}")
    code, output = sweep(str(path), "--json", str(out))
    assert code == 2 and "exists; give --resume" in output


# -- the runs ------------------------------------------------------------------------------------
def test_the_runs_are_evaluates_runs_with_their_policy_and_base_seed(tmp_path: Path):
    path = write_sweep(tmp_path, controllers='["frontier", "maxq"]', seeds="[3]")
    out = tmp_path / "out.json"
    code, output = sweep(str(path), "--json", str(out))
    assert code == 0, output
    data = json.loads(out.read_text())
    scene = load_scene(tmp_path / "tiny.txt")
    policy, _ = load_policy(None)
    expected = []
    for controller in ("frontier", "maxq"):
        config = EvaluationConfig(
            controller, cases=select_cases("equal,travel"), repeats=1, max_steps=300, seed=3
        )
        chosen = policy if controller == "maxq" else None
        for record in evaluate([scene], config, policy=chosen):
            label = "shipped" if controller == "maxq" else None
            expected.append({**record.as_dict(), "policy": label, "base_seed": 3})
    assert data["runs"] == expected
    summary = data["summary"]
    assert summary["partial"] is False and summary["failed"] == []
    assert [g["controller"] for g in summary["groups"]] == ["frontier", "maxq"]
    (attribution,) = summary["attribution"]
    assert attribution["attribution"]["best_rule"] == "frontier"
    assert summary["attribution"][0]["attribution"]["controllers"]["maxq"]["clusters"] == 2
    assert "Wrote 8 runs" in output


def test_an_interrupted_sweep_leaves_its_runs_and_resume_does_the_rest(tmp_path: Path):
    path = write_sweep(tmp_path, seeds='"0-1"')
    spec = read_sweep(path)
    scenes = [load_scene(tmp_path / "tiny.txt")]
    plan = plan_sweep(spec, scenes, ["shipped"])
    out = tmp_path / "out.json"
    identity = {
        "sweep": spec.as_dict(),
        "policies": {},
        "scenes": scene_facts([(scenes[0], str(tmp_path / "tiny.txt"))]),
    }
    output = SweepOutput(out, plan, identity, every=0.0)

    def interrupt_after_three(unit, outcome) -> None:
        output.add(unit, outcome)
        if len(output.runs) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(plan, scenes, [], LocalExecutor(1), on_outcome=interrupt_after_three)
    partial = json.loads(out.read_text())
    assert len(partial["runs"]) == 3
    assert partial["summary"]["partial"] is True
    assert (partial["summary"]["done"], partial["summary"]["planned"]) == (3, 8)

    code, said = sweep(str(path), "--json", str(out), "--resume", "--jobs", "2")
    assert code == 0, said
    assert "3 already in" in said
    assert json.loads(out.read_text())["runs"] == runs_here(path)
    # Another grid does not resume this file.
    other = write_sweep(tmp_path, seeds='"0-2"')
    code, said = sweep(str(other), "--json", str(out), "--resume")
    assert code == 2 and "written by another sweep (its sweep differ)" in said
    # Runs an older console wrote (without the criteria it records now) are not mixed in.
    data = json.loads(out.read_text())
    for run in data["runs"]:
        del run["turns"]
    out.write_text(json.dumps(data))
    path = write_sweep(tmp_path, seeds='"0-1"')  # this sweep's file again
    code, said = sweep(str(path), "--json", str(out), "--resume")
    assert code == 2 and "its runs lack turns, so an older console wrote them" in said


# -- a real hri-console process ------------------------------------------------------------------
def _workers_of(parent: int) -> list[int]:
    """The sweep's worker processes (spawned children, not multiprocessing's tracker)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            command = (entry / "cmdline").read_bytes()
        except (OSError, IndexError):
            continue
        if ppid == parent and b"spawn_main" in command:
            found.append(int(entry.name))
    return found


def _start(path: Path, out: Path, *more: str) -> subprocess.Popen[str]:
    """The sweep as a user starts it in a terminal: Ctrl-C (SIGINT) at its default, even when
    these tests run in a background job, whose children inherit SIGINT ignored (and Python
    then raises no KeyboardInterrupt)."""
    args = [*CLI, "sweep", str(path), "--json", str(out), *more]
    return subprocess.Popen(
        args,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_for_runs(out: Path, process: subprocess.Popen[str], count: int) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and process.poll() is None:
        try:
            if json.loads(out.read_text())["summary"]["done"] >= count:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"no {count} runs in {out}")


def test_ctrl_c_leaves_a_valid_partial_json(tmp_path: Path):
    # 6,400 runs: far from done when the first write of the file (at most 2 s in) is seen,
    # however fast the machine (320 were all done by then on a quiet one).
    path = write_sweep(tmp_path, seeds='"0-99"', repeats="16")
    out = tmp_path / "out.json"
    process = _start(path, out)
    _wait_for_runs(out, process, 1)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    data = json.loads(out.read_text())
    assert data["summary"]["partial"] is True and 1 <= len(data["runs"]) < 6400
    assert f"interrupted: {len(data['runs'])} of 6400 runs are in" in stderr


def test_a_worker_killed_under_a_running_sweep_costs_a_rerun_not_a_run(tmp_path: Path):
    path = write_sweep(tmp_path)  # 4 runs: 3 left, both workers busy, after the first
    out = tmp_path / "out.json"
    process = _start(path, out, "--jobs", "2")
    _wait_for_runs(out, process, 1)
    (victim, *_) = _workers_of(process.pid)
    os.kill(victim, signal.SIGKILL)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    assert "1 unit(s) ran again after their worker died" in stdout
    assert json.loads(out.read_text())["runs"] == runs_here(path)


def test_units_whose_workers_keep_dying_are_reported_failed_and_the_sweep_ends(tmp_path: Path):
    path = write_sweep(tmp_path, cases='["equal"]')  # 2 runs
    out = tmp_path / "out.json"
    process = _start(path, out)
    stop = threading.Event()
    killed: set[int] = set()

    def kill_every_worker() -> None:
        while not stop.is_set():
            for pid in set(_workers_of(process.pid)) - killed:
                killed.add(pid)
                os.kill(pid, signal.SIGKILL)
            time.sleep(0.01)

    killer = threading.Thread(target=kill_every_worker, daemon=True)
    killer.start()
    try:
        _, stderr = process.communicate(timeout=120)
    finally:
        stop.set()
        killer.join()
    assert process.returncode == 1, stderr
    assert "2 unit(s) failed:" in stderr
    assert "frontier seed 0 scene 'tiny' start 1 case 'equal' repeat 0" in stderr
    assert "its worker process died (SIGKILL), on each of its 2 attempts" in stderr
    data = json.loads(out.read_text())
    assert data["runs"] == [] and len(data["summary"]["failed"]) == 2
    assert len(killed) == 4  # two attempts of each unit
