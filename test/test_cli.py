"""The piezo-openloop command's user-error contract: one line naming the fault, exit 2."""

from __future__ import annotations

import pytest

from piezo_openloop.cli.commands import COMMANDS
from piezo_openloop.cli.main import main as cli
from piezo_openloop.io import RunData, write_lab_csv


def _one_line_error(capsys, args: list[str], *fragments: str) -> None:
    assert cli(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    for f in fragments:
        assert f in err, err


def test_identify_refuses_a_run_without_reversal(tmp_path, capsys):
    import numpy as np

    t = np.arange(2000) / 1000.0
    run = RunData(time=t, drive_voltage=10 * t, displacement=1e-6 * t, sample_rate_hz=1000.0)
    csv = tmp_path / "ramp.csv"
    write_lab_csv(csv, run)
    _one_line_error(
        capsys,
        [
            "identify",
            "--data",
            f"hysteresis={csv}",
            "--parts",
            "hysteresis",
            "--out",
            str(tmp_path / "m.yaml"),
        ],
        "ramp.csv",
    )


FEEDFORWARD_NONE = [
    "feedforward",
    "--model",
    "none.yaml",
    "--reference",
    "none.csv",
    "--out",
    "o.csv",
]


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["identify", "--data", "warp=x.csv", "--out", "m.yaml"], "'warp'"),
        (["run", "--config", "no_such_config"], "no_such_config"),
        (["run", "--set", "actuator_driver:limits.v_max=5000"], "limits.v_max"),
        (["run", "--bypass", "shaper"], "--bypass"),
        (["simulate", "--scenario", "nope"], "nope"),
        (["identify", "--data", "x.csv", "--out", "m.yaml", "--option", "shaped"], "KEY=VALUE"),
        (
            ["identify", "--data", "x.csv", "--out", "m.yaml", "--option", "hysteresis_model=x"],
            "hysteresis_model",
        ),
        (["identify", "--data", "x.csv", "--out", "m.yaml", "--option", "knots=3"], "knots"),
        (FEEDFORWARD_NONE, "--config"),
        (
            [*FEEDFORWARD_NONE, "--default-limits"],
            "none.csv",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, args, fragment):
    monkeypatch.chdir(tmp_path)
    _one_line_error(capsys, args, fragment)


def test_simulate_writes_a_lab_csv(tmp_path):
    out = tmp_path / "sim.csv"
    assert cli(["simulate", "--scenario", "step_30v", "--out", str(out)]) == 0
    from piezo_openloop.io import load_run

    run = load_run(out)
    assert run.time.size == 1000 and run.displacement is not None


def test_identify_takes_options_for_the_model_type(tmp_path, capsys):
    from piezo_openloop.params.files import load_params
    from piezo_openloop.workflows.experiments import open_loop_run, triangle

    csv = tmp_path / "tri.csv"
    write_lab_csv(csv, open_loop_run(triangle(60e-6), seed=11))
    out = tmp_path / "m.yaml"
    args = ["identify", "--data", f"hysteresis={csv}", "--parts", "hysteresis", "--out", str(out)]
    opts = ["--option", "hysteresis_model=shaped_pi", "--option", "n_operators=6"]
    assert cli([*args, *opts]) == 0
    assert "model shaped_pi, 6 operators x 10 knots" in capsys.readouterr().out
    hyst = load_params(out)["hysteresis"]
    assert hyst["type"] == "shaped_pi" and len(hyst["thresholds"]) == 6


def test_feedforward_drive_is_the_drive_of_the_simulated_chain(tmp_path, capsys):
    from pathlib import Path

    import numpy as np

    from piezo_openloop.graph.runconfig import resolve_run
    from piezo_openloop.graph.simulate import simulate_run
    from piezo_openloop.io import read_drive_csv, write_reference_csv

    sim = simulate_run(resolve_run("default", "step_30v"))
    ref, out = tmp_path / "ref.csv", tmp_path / "drive.csv"
    write_reference_csv(ref, sim.time, sim.reference, sample_rate_hz=sim.sample_rate_hz)
    model = Path(__file__).resolve().parents[1] / "config" / "models" / "bimorph.yaml"
    args = ["feedforward", "--model", str(model), "--reference", str(ref), "--out", str(out)]
    assert cli([*args, "--default-limits"]) == 0
    assert f"{sim.time.size} samples" in capsys.readouterr().out
    np.testing.assert_array_equal(read_drive_csv(out).voltage, sim.drive_voltage)


def test_a_command_imports_only_its_own_modules():
    """`run` registers only its own arguments (cli/main.build_parser): the command's
    process does not import compare, diagnose, identify, scipy.signal or matplotlib."""
    import json
    import subprocess
    import sys

    probe = (
        "import json, sys\n"
        "from piezo_openloop.cli.main import main\n"
        "status = main(['run', '--set', 'actuator_driver:limits.v_max=5000'])\n"
        "print(json.dumps([status, sorted(sys.modules)]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout
    status, modules = json.loads(out)
    assert status == 2  # refused before any process starts
    heavy = ("piezo_openloop.compare", "piezo_openloop.diagnose", "piezo_openloop.identify")
    heavy += ("scipy.signal", "matplotlib")
    assert not [m for m in heavy if m in modules]


@pytest.mark.parametrize("command", ["run", "compare", "diagnose", "reindex"])
def test_the_parser_of_one_command_is_that_of_the_full_parser(command):
    from piezo_openloop.cli.main import build_parser

    def options(parser):
        sub = next(a for a in parser._actions if a.dest == "command")
        return sorted(
            (a.dest, tuple(a.option_strings), a.nargs, a.required, str(a.default))
            for a in sub.choices[command]._actions
        )

    full, own = build_parser(), build_parser(command)
    assert options(own) == options(full) and len(options(full)) > 1
    sub = next(a for a in own._actions if a.dest == "command")
    assert set(sub.choices) == set(next(a for a in full._actions if a.dest == "command").choices)


def test_help_and_an_unknown_command_still_list_every_command(capsys):
    with pytest.raises(SystemExit) as exc:
        cli(["no-such-command"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err and "diagnose" in err and "reindex" in err


@pytest.mark.parametrize("command", [None, *COMMANDS])
def test_every_help_renders(command, capsys):
    """argparse expands ``%`` in help strings: a bare ``%`` crashed ``--help`` (it did for
    the top level and ``identify``)."""
    argv = ["--help"] if command is None else [command, "--help"]
    with pytest.raises(SystemExit) as exc:
        cli(argv)
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "usage:" in out and (command is None or command in out)
