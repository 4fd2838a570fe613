"""The console command ``gazedrake``: ``gazedrake simulate`` and ``gazedrake
study`` have the help, the errors and the exit codes of scripts/simulate.py
and scripts/run_experiment.py, whose parsers they are; the installed entry
point runs them."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPOSITORY, load_script

from gazedrake import cli

COMMANDS = {"simulate": ("simulate", "simulate.py"), "study": ("run_experiment", "run_experiment.py")}
"""Each console command: its script's module name and the script's prog."""


def _ended(main, argv, capsys) -> tuple[int, str, str]:
    """The exit code, stdout and stderr of ``main(argv)``, which may return
    its code or raise SystemExit with it (argparse's --help and errors)."""
    try:
        code = main(argv)
    except SystemExit as stop:
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


def _same_text(text: str, prog: str) -> str:
    """``text`` with ``prog`` named PROG where a command names itself (its
    usage line and its "prog: error:" lines) and whitespace collapsed
    (argparse wraps the usage lines by the length of the name)."""
    text = text.replace(f"usage: {prog} ", "usage: PROG ").replace(f"{prog}: ", "PROG: ")
    return " ".join(text.split())


def _script_and_command(command, argv, capsys):
    """What the script and ``gazedrake COMMAND`` give for ``argv``, each with
    its own name made PROG."""
    module, prog = COMMANDS[command]
    script = _ended(load_script(module).main, argv, capsys)
    console = _ended(cli.main, [command, *argv], capsys)
    return ([script[0], *(_same_text(t, prog) for t in script[1:])],
            [console[0], *(_same_text(t, f"gazedrake {command}") for t in console[1:])])


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_help_is_the_scripts_apart_from_the_name(command, capsys):
    script, console = _script_and_command(command, ["--help"], capsys)
    assert script[0] == console[0] == 0
    assert script[1] == console[1]
    assert console[1].startswith("usage: PROG ") and "Exit codes: 0 done" in console[1]


@pytest.mark.parametrize("command, argv", [
    ("simulate", ["--duration", "soon"]),            # argparse's type check
    ("simulate", ["--seed", "-1", "--check"]),       # a scenario error, after parsing
    ("study", []),                                   # no --study
    ("study", ["--study", "paper", "--values", "1"]),  # a flag the study does not use
    ("study", ["--study", "paper", "--set", "random_seed: 3"]),  # a field the study sets
])
def test_a_bad_argument_ends_as_in_the_script(command, argv, capsys, tmp_path):
    argv = [*argv, "--output", str(tmp_path / "out")] if argv else argv
    script, console = _script_and_command(command, argv, capsys)
    assert script == console
    assert console[0] == 2 and "PROG" in console[2]


@pytest.mark.parametrize("argv, message", [([], "required"), (["simulation"], "invalid choice")])
def test_a_missing_or_unknown_command_is_one_line_and_exit_code_2(argv, message, capsys):
    code, out, err = _ended(cli.main, argv, capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("gazedrake: error:") and message in err


def test_the_top_level_help_names_each_command(capsys):
    code, out, _ = _ended(cli.main, ["--help"], capsys)
    assert code == 0
    assert all(f"  {name} " in out for name in cli.COMMANDS)


def _installed_command() -> Path:
    """The console script pip installed beside this interpreter."""
    command = Path(sys.executable).parent / "gazedrake"
    if not command.exists():
        found = shutil.which("gazedrake")
        if found is None:
            pytest.fail("no gazedrake console script: install the package (bash scripts/setup.sh)")
        command = Path(found)
    return command


def test_the_installed_command_checks_a_trial(tmp_path):
    run = subprocess.run([str(_installed_command()), "simulate", "--check", "--output", str(tmp_path)],
                         capture_output=True, text=True, timeout=300, cwd=REPOSITORY)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "the diagram builds and takes its first update" in run.stdout


def test_the_installed_command_refuses_as_the_script_does(tmp_path):
    arguments = ["--study", "paper", "--trials", "0"]
    console = subprocess.run([str(_installed_command()), "study", *arguments],
                             capture_output=True, text=True, timeout=300, cwd=REPOSITORY)
    script = subprocess.run([sys.executable, "scripts/run_experiment.py", *arguments],
                            capture_output=True, text=True, timeout=300, cwd=REPOSITORY)
    assert console.returncode == script.returncode == 2
    assert console.stderr.replace("gazedrake study", "run_experiment.py") == script.stderr
