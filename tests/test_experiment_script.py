"""scripts/run_experiment.py: bad arguments, exit codes, outputs."""

import subprocess
import sys

import pytest
from conftest import REPOSITORY, load_script


def _script():
    return load_script("run_experiment")


SMALL = ["--trials", "1", "--duration", "2", "--workers", "1",
         "--no-progress", "--no-logs"]


@pytest.mark.parametrize("arguments, named", [
    (["--study", "paper", "--workers", "0"], "--workers"),
    (["--study", "paper", "--workers", "-3"], "--workers"),
    (["--study", "noise", "--values", "abc"], "--values"),
    (["--study", "fov", "--values", "40", "nan"], "--values"),
    (["--study", "decision_time", "--values", "soon"], "--values"),
    (["--study", "all", "--values", "abc"], "--values"),
    (["--study", "paper", "--duration", "nan"], "--duration"),
    (["--study", "paper", "--duration", "0"], "--duration"),
    (["--study", "paper", "--trials", "0"], "--trials"),
    (["--study", "paper", "--seed", "-1"], "--seed"),
    (["--study", "paper", "--sensitivities", "-0.01"], "--sensitivities"),
    (["--study", "bogus"], "--study"),
    (["--trials", "2"], "--study"),
    (["--study", "paper", "--set", "task: {grasp_sensitivity: -1}"],
     "task.grasp_sensitivity"),
    (["--study", "paper", "--scenario", "no/such/file.yaml"],
     "no/such/file.yaml"),
])
def test_a_bad_argument_is_one_line_naming_it_and_exit_code_2(
        arguments, named, capsys, tmp_path):
    with pytest.raises(SystemExit) as stop:
        code = _script().main(arguments + ["--output", str(tmp_path)])
        raise SystemExit(code)
    assert stop.value.code == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and named in error, error
    assert not (tmp_path / "results.csv").exists()


def test_an_output_that_is_a_file_is_one_line_and_exit_code_2(tmp_path,
                                                              capsys):
    path = tmp_path / "a_file"
    path.write_text("")
    assert _script().main(["--study", "paper", "--output", str(path)]
                          + SMALL) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "--output" in error


def test_no_arguments_print_usage_and_exit_code_2():
    run = subprocess.run([sys.executable, "scripts/run_experiment.py"],
                         cwd=REPOSITORY, capture_output=True, text=True,
                         env={"PYTHONPATH": str(REPOSITORY),
                              "PATH": "/usr/bin:/bin"}, timeout=120)
    assert run.returncode == 2
    assert run.stderr.startswith("usage: run_experiment.py")
    assert "--study" in run.stderr and not run.stdout


def test_a_study_whose_trial_failed_exits_1_naming_it(tmp_path, capsys, monkeypatch):
    from gazedrake.experiment import study_runs
    from gazedrake.experiment.worker import spec_row
    script = _script()

    def every_trial_fails(specs, base_yaml, **kwargs):
        return [spec_row(s, s.key(base_yaml), "error", "RuntimeError: boom")
                for s in specs]
    monkeypatch.setattr(study_runs, "run_trials", every_trial_fails)
    assert script.main(["--study", "decision_time", "--values", "zero",
                        "--strategies", "random", "--output", str(tmp_path)]
                       + SMALL) == 1
    assert "1 of 1 trials failed: random 0.01 zero seed 0" in capsys.readouterr().err
    summary = (tmp_path / "summary.md").read_text()
    assert "0 trials ok, 1 failed" in summary and "boom" in summary


def test_script_writes_results_summary_and_figure(tmp_path, capsys):
    assert _script().main([
        "--study", "decision_time", "--values", "zero", "--strategies",
        "random", "round_robin", "--trials", "2", "--duration", "3",
        "--workers", "1", "--output", str(tmp_path), "--no-progress",
        "--no-logs"]) == 0
    for name in ("results.csv", "summary.md", "decision_time_sweep.png",
                 "base_scenario.yaml"):
        assert (tmp_path / name).stat().st_size > 0, name
    out = capsys.readouterr().out
    assert "| decision_time | zero | 1 | round_robin |" in out
    assert "Seeds 0-1" in out
