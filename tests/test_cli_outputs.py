"""Outputs that can be trusted: the output folder is written as a temporary sibling and renamed
into place (metrics.json last, nothing of an older run left beside a new one), and an interrupted
``simulate`` stops at its next step, writes what it has and exits 130."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from drake_fold.cli_args import CliError, OutputFolder, check_out_dir


def test_output_folder_replaces_an_older_run_as_a_whole(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "replay.html").write_text("old run")
    with OutputFolder(out) as folder:
        assert folder.path != out and folder.path.parent == tmp_path
        (folder.path / "metrics.json").write_text("{}")
        assert (out / "replay.html").exists()  # the old run stays until the new one is done
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temporary folder left


def test_output_folder_is_discarded_on_an_error(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(RuntimeError), OutputFolder(out) as folder:
        (folder.path / "log.npz").write_bytes(b"half")
        raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []


def test_check_out_dir(tmp_path):
    (tmp_path / "f").write_text("x")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "a").write_text("x")
    (tmp_path / "empty").mkdir()
    for bad, word in (("f", "not a folder"), ("f/sub", "not a folder"), ("full", "--force")):
        with pytest.raises(CliError, match=word):
            check_out_dir(tmp_path / bad)
    check_out_dir(tmp_path / "full", force=True)
    check_out_dir(tmp_path / "empty")
    check_out_dir(tmp_path / "new" / "deeper")
    assert not (tmp_path / "new").exists()  # checked, not created


@pytest.fixture(scope="module")
def stopped_run():
    """A run told to stop 3 s (wall) after it started: (result, wall time from the first
    True of the stop callback to run_simulation's return [s])."""
    from drake_fold.control.presets import load_preset
    from drake_fold.scenario import load_scenario
    from drake_fold.simulation import run_simulation

    scenario = load_scenario("two_folds")
    scenario.duration_limit = 60.0
    state: dict = {}

    def stop() -> bool:
        now = time.perf_counter()
        state.setdefault("start", now)
        if now - state["start"] > 3.0:
            state.setdefault("first_true", now)
            return True
        return False

    result = run_simulation(scenario, load_preset("default"), record=False, progress=False,
                            stop=stop)
    return result, time.perf_counter() - state["first_true"]


def test_a_stopped_run_ends_at_its_next_step(stopped_run):
    result, latency = stopped_run
    assert result.interrupted
    assert latency < 1.0, f"{latency:.2f} s from the stop request to the end of the run"
    assert 0.0 < result.sim_time < 60.0
    t = result.logs["t"]
    assert t[-1] <= result.sim_time + 1e-9 and result.sim_time - t[-1] <= 0.02 + 1e-9
    assert all(len(v) == len(t) for k, v in result.logs.items() if not k.startswith("particles"))


def test_the_partial_run_is_written_with_interrupted_true(stopped_run, tmp_path):
    from drake_fold.report import write_report

    result, _ = stopped_run
    out = tmp_path / "run"
    out.mkdir()
    (out / "replay.html").write_text("an older run's replay")
    metrics = write_report(result, out)
    assert metrics["interrupted"] is True
    on_disk = json.loads((out / "metrics.json").read_text())
    assert on_disk["interrupted"] is True and on_disk["sim"]["sim_time_s"] == pytest.approx(
        result.sim_time)
    assert not (out / "replay.html").exists()  # nothing of the older run is left
    with np.load(out / "log.npz") as logs:
        assert logs["t"][-1] == pytest.approx(result.logs["t"][-1])
    assert (out / "events.jsonl").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_simulate_exits_130_with_the_partial_run(tmp_path, sig):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "drake_fold.cli", "simulate", "--out",
                             str(out), "--no-replay", "--duration", "60"],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines = []
    for line in proc.stderr:  # the progress lines (one per 5 s simulated off a terminal)
        lines.append(line)
        if "t=" in line and "t=  0." not in line:
            break
    proc.send_signal(sig)
    t_signal = time.perf_counter()
    _, rest = proc.communicate(timeout=120)
    assert proc.returncode == 130, "".join(lines) + rest
    assert time.perf_counter() - t_signal < 60.0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["sim"]["sim_time_s"] < 60.0
    assert {"log.npz", "events.jsonl", "metrics.json"} <= {p.name for p in out.iterdir()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert signal.Signals(sig).name in rest and "interrupted" in rest


def test_interrupt_handler_is_restored():
    from drake_fold.commands.simulate import StopFlag

    before = signal.getsignal(signal.SIGINT)
    flag = StopFlag()
    with flag.installed():
        assert signal.getsignal(signal.SIGINT) != before
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        assert flag()
        with pytest.raises(KeyboardInterrupt):  # a second signal stops at once
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
    assert signal.getsignal(signal.SIGINT) == before


def test_the_command_table_is_every_commands_own_name_and_help():
    """``drake-fold --help`` lists the commands from their sources without importing them;
    the listing must be what each module registers."""
    import argparse

    from drake_fold.cli import build_parser, command_table

    table = command_table()
    full = build_parser()  # every module imported and registered
    sub = next(a for a in full._actions if isinstance(a, argparse._SubParsersAction))
    registered = {c.dest: c.help for c in sub._choices_actions}
    assert {name: text for name, (_, text) in table.items()} == registered
    assert {"simulate", "compare", "cell", "faults", "hardware"} <= set(table)


def test_help_imports_no_command_module():
    import subprocess
    import sys

    code = ("import sys; from drake_fold.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "mods = [m for m in sys.modules if m.startswith('drake_fold.commands.')]\n"
            "heavy = [m for m in ('numpy', 'pydrake') if m in sys.modules]\n"
            "print(mods, heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip().splitlines()[-1]
    assert out == "[] []", out


def test_every_commands_help_imports_no_heavy_library():
    """``drake-fold CMD --help`` builds one parser: Drake, OpenCV, SciPy, filterpy, matplotlib
    and numba (each 0.3-2 s to import) are imported when a command runs, not for its help."""
    import subprocess
    import sys

    from drake_fold.cli import command_table

    heavy = ("pydrake", "cv2", "scipy", "filterpy", "matplotlib", "numba")
    code = ("import sys; from drake_fold.cli import main\n"
            "for name in sys.argv[1:]:\n"
            "    try:\n        main([name, '--help'])\n    except SystemExit:\n        pass\n"
            f"print(sorted(m for m in {heavy!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, *command_table()], capture_output=True,
                         text=True, timeout=120, check=True).stdout.strip().splitlines()[-1]
    assert out == "[]", out
