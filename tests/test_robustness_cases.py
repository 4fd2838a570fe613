"""Every case of issue 28 and of its list of open cases, one row each: the
command, what the case prepares on disk, the exit code and a fragment of
the line the command must end with, and, where a case is about a file
kept, what must still be on disk afterwards. Each row runs the script's
main() in this process (the few that need a process of their own, a
signal, a closed pipe or a locale, are the tests at the end). No row may
print a traceback."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import REPOSITORY, InstantPool, load_script

from gazedrake.commands import simulate as simulate_command
from gazedrake.experiment import runner, studies
from gazedrake.experiment.results_file import RESULT_FIELDS, read_rows
from gazedrake.experiment.specs import ConditionGrid
from gazedrake.experiment.worker import TrialOutcome, spec_row
from gazedrake.output_files import FolderLock

SCRIPTS = {name: load_script(name) for name in (
    "simulate", "run_experiment", "render_diagram", "benchmark", "learn_policy", "learn_observation_model")}

OUT = "{out}"
CHECK = ["--output", OUT, "--check"]
RUN = ["--duration", "1", "--no-replay", "--output", OUT]
PAPER = ["--study", "paper", "--strategies", "random", "--sensitivities", "0.01", "--no-oracle",
         "--duration", "1", "--workers", "1", "--no-progress", "--no-logs", "--output", OUT]
"""A paper study of one condition and one-second trials."""


def _set(text, *rest):
    return ["--set", text, *rest]


# --- what the cases prepare ----------------------------------------------

def _edited_npz(source, target, **changes):
    """A copy of the .npz ``source`` with arrays replaced (None: removed)."""
    with np.load(REPOSITORY / source) as data:
        arrays = {key: data[key] for key in data}
    for key, value in changes.items():
        if value is None:
            arrays.pop(key)
        else:
            arrays[key] = value
    np.savez(target, **arrays)


POLICY, MODEL = "models/arm_policy.npz", "models/observation_model_v2.npz"


def _q(values):
    return np.full((16, 5), values, float)


def _covs(edit):
    with np.load(REPOSITORY / MODEL) as data:
        covs = data["covs"].copy()
    edit(covs)
    return covs


def _negative_variance(covs):
    covs[3, 0, 0] = -1e-4


def _not_positive_definite(covs):
    covs[3, 0, 1] = covs[3, 1, 0] = 10.0


LEARNT = {
    # file name -> how it is made from the committed file
    "q_cut.npz": lambda path: path.write_bytes((REPOSITORY / POLICY).read_bytes()[:900]),
    "q_empty.npz": lambda path: path.write_bytes(b""),
    "q_readme.npz": lambda path: path.write_bytes((REPOSITORY / "README.md").read_bytes()[:4000]),
    "q_shape.npz": lambda path: _edited_npz(POLICY, path, q=np.zeros((3, 2))),
    "q_version.npz": lambda path: _edited_npz(POLICY, path, format_version=np.int64(9)),
    "q_missing.npz": lambda path: _edited_npz(POLICY, path, q=None),
    "q_pickled.npz": lambda path: _edited_npz(POLICY, path, q=np.array([{"q": 1}, None], dtype=object)),
    "q_nan.npz": lambda path: _edited_npz(POLICY, path, q=_q(np.nan)),
    "q_inf.npz": lambda path: _edited_npz(POLICY, path, q=_q(np.inf)),
    "q_text.npz": lambda path: _edited_npz(POLICY, path, q=np.full((16, 5), "x")),
    "q_config.npz": lambda path: _edited_npz(POLICY, path, config_json=np.str_('{"episodes": ')),
    "m_cut.npz": lambda path: path.write_bytes((REPOSITORY / MODEL).read_bytes()[:5000]),
    "m_missing.npz": lambda path: _edited_npz(MODEL, path, covs=None),
    "m_shape.npz": lambda path: _edited_npz(MODEL, path, means=np.zeros((405, 3))),
    "m_version.npz": lambda path: _edited_npz(MODEL, path, format_version=np.int64(7)),
    "m_negative_variance.npz": lambda path: _edited_npz(MODEL, path, covs=_covs(_negative_variance)),
    "m_not_positive_definite.npz": lambda path: _edited_npz(MODEL, path, covs=_covs(_not_positive_definite)),
    "m_nan.npz": lambda path: _edited_npz(MODEL, path, means=np.full((405, 2), np.nan)),
    "m_negative_count.npz": lambda path: _edited_npz(MODEL, path, counts=np.full(405, -1)),
}


def _policy(name):
    return _set(f"policy: {{q_file: '{{dir}}/{name}'}}")


def _model(name):
    return _set(f"perception: {{model_file: '{{dir}}/{name}'}}")


# --- the table ---------------------------------------------------------------

CASES = [
    # (id, script, arguments, exit code, fragment of the last line)
    # 4. repeated --set, in order
    ("set-repeated-first-kept", "simulate",
     _set("task: {grasp_sensitivity: 99}", *_set("random_seed: 1", *CHECK)), 2, "task.grasp_sensitivity"),
    # 3. damaged learnt files, at --check
    *[(f"learnt-{name}", "simulate", [*(_policy if name.startswith("q_") else _model)(name), *CHECK], 2,
       fragment)
      for name, fragment in (
          ("q_cut.npz", "q_cut.npz is not a .npz archive"),
          ("q_empty.npz", "q_empty.npz is empty"),
          ("q_readme.npz", "q_readme.npz is not a .npz archive"),
          ("q_shape.npz", "q_shape.npz: q has shape (3, 2), expected (16, 5)"),
          ("q_version.npz", "q_version.npz: format version 9, expected 1"),
          ("q_missing.npz", "q_missing.npz has no array q"),
          ("q_pickled.npz", "q_pickled.npz: q holds Python objects"),
          ("q_nan.npz", "q_nan.npz: q holds NaN or infinite values"),
          ("q_inf.npz", "q_inf.npz: q holds NaN or infinite values"),
          ("q_text.npz", "q_text.npz: q has dtype <U1, expected numbers"),
          ("q_config.npz", "q_config.npz: config_json is not the policy's config"),
          ("m_cut.npz", "m_cut.npz is not a .npz archive"),
          ("m_missing.npz", "m_missing.npz has no array covs"),
          ("m_shape.npz", "m_shape.npz: means has shape (405, 3), expected (405, 2)"),
          ("m_version.npz", "m_version.npz: format version 7, expected 3"),
          ("m_negative_variance.npz", "covs of cell 3 is not positive definite"),
          ("m_not_positive_definite.npz", "covs of cell 3 is not positive definite"),
          ("m_nan.npz", "m_nan.npz: means holds NaN or infinite values"),
          ("m_negative_count.npz", "m_negative_count.npz: counts holds negative values"))],
    ("learnt-study-checks-its-policy", "run_experiment", [*_policy("q_cut.npz"), *PAPER], 2,
     "q_cut.npz is not a .npz archive"),
    # 2. every seed and flag before the first trial; labels that ran
    ("E03-last-seed-past-range", "run_experiment", ["--seed", str(2**63 - 2), "--trials", "3", *PAPER], 2,
     "--seed 9223372036854775806 with --trials 3: the last trial's seed"),
    ("E04-duplicate-sensitivity", "run_experiment",
     ["--study", "paper", "--strategies", "random", "--sensitivities", "0.01", "0.01", *PAPER[6:]], 2,
     "--sensitivities: 0.01 is given twice"),
    ("duplicate-strategy", "run_experiment", ["--study", "paper", "--strategies", "random", "random", *PAPER[4:]],
     2, "--strategies: random is given twice"),
    ("E21-set-perception-mode", "run_experiment", [*_set("perception: {mode: oracle}"), *PAPER], 2,
     "--set perception.mode: the study sets it"),
    ("E23-set-random-seed", "run_experiment", [*_set("random_seed: 7"), *PAPER], 2,
     "--set random_seed: the study sets it"),
    ("set-strategy-in-a-study", "run_experiment", [*_set("arbiter: {strategy: reward}"), *PAPER], 2,
     "--set arbiter.strategy: the study sets it"),
    ("set-a-tag-then-the-seed-in-a-study", "run_experiment",
     [*_set("camera: {focal: !FovDegrees {y: 38.6}}"), *_set("random_seed: 3"), *PAPER], 2,
     "--set random_seed: the study sets it"),
    # 6. the rest: open-cases.md
    ("Y10-variant-tag-on-a-plain-section", "simulate", _set("task: !FovDegrees {grasp_sensitivity: 0.02}", *CHECK),
     2, "task: tag !FovDegrees names a kind of value"),
    ("Y13-list-for-a-variant", "simulate", _set("camera: {focal: [30, 40]}", *CHECK), 2,
     "camera.focal must be a mapping with its tag"),
    ("Y30-null-section", "simulate", _set("perception: null", *CHECK), 2,
     "perception must be a mapping of its fields, got None"),
    ("Y45-underscore-key", "simulate", _set("_task: {grasp_sensitivity: 5.0}", *CHECK), 2,
     "key '_task' is not a field name"),
    ("Y48-integer-key", "simulate", _set("1: 2", *CHECK), 2, "key '1' is not a field name"),
    ("Y49-empty-key", "simulate", _set("'': 1", *CHECK), 2, "key '' is not a field name"),
    ("Y51-empty-set", "simulate", _set("", *CHECK), 2, "override is empty"),
    ("C05-spawn-region-of-one-point", "simulate",
     _set("workspace: {spawn_x: [0.25, 0.25], spawn_y: [-0.1, -0.1], min_object_spacing: 0.0}", *RUN), 2,
     "workspace.spawn_x/spawn_y: the spawn region's diagonal 0 m is shorter than an object's diameter"),
    ("C06-rest-over-the-container", "simulate", _set("workspace: {rest_xy: [0.24, -0.24]}", *RUN), 2,
     "workspace.rest_xy [0.24, -0.24]: the resting hand would stand over the container"),
    ("C13-more-initial-objects-than-fit", "simulate", _set("task: {initial_objects: 80}", *RUN), 2,
     "task.initial_objects 80: the 2 spawn regions hold at most"),
    ("C14-one-pixel-camera", "simulate", _set("camera: {width: 1, height: 1}", *RUN), 2,
     "camera.width must be in [32, 4096]"),
    ("C18-no-label-image", "simulate", _set("camera: {label: false}", *RUN), 2,
     "camera.label must be true"),
    ("C25-one-particle", "simulate", _set("perception: {n_particles: 1}", *RUN), 2,
     "perception.n_particles must be in [10, 1,000,000]"),
    ("C29-camera-fps-1e-300", "simulate", _set("camera: {fps: 1.0e-300}", *RUN), 2,
     "camera.fps must be in [0.1, 1000] Hz"),
    ("C35-zero-with-a-fixed-time", "simulate",
     _set("arbiter: {decision_time: zero, fixed_decision_time: 5.0}", *RUN), 2,
     "arbiter.fixed_decision_time 5 s is charged only when arbiter.decision_time is fixed"),
    ("A08-empty-scenario-name", "simulate", ["--scenario", "", *CHECK], 2, "--scenario: must not be empty"),
    ("A17-folder-name-too-long", "simulate", ["--check", "--output", "{dir}/" + "x" * 300], 2,
     "File name too long"),
    ("trial-log-is-a-folder", "simulate", RUN, 2, "trial_log.jsonl is a folder"),
    ("E11-results-under-proc", "run_experiment",
     ["--study", "fig5", "--strategies", "random", "--sensitivities", "0.01", "--no-oracle", "--trials", "1",
      "--duration", "1", "--decision-times", "zero", "--results", "/proc/gz_results", "--workers", "1",
      "--no-progress", "--output", OUT], 2, "--results /proc/gz_results cannot be created"),
    ("R08-logs-is-a-file", "run_experiment", [*PAPER[:-3], "--output", OUT], 2, "logs is a file, not a folder"),
    ("O09-diagram-under-proc", "render_diagram", ["--output", "/proc/gz.svg"], 4, "cannot write /proc/gz.svg"),
    ("O10-benchmark-output-not-json", "benchmark", ["--only", "learning", "--output", "{out}/b.json"], 2,
     "b.json is not JSON"),
    ("simulate-folder-locked", "simulate", RUN, 2, "is in use by another process"),
]

PREPARE = {
    "trial-log-is-a-folder": lambda tmp: (tmp / "out" / "trial_log.jsonl").mkdir(parents=True),
    "R08-logs-is-a-file": lambda tmp: ((tmp / "out").mkdir(), (tmp / "out" / "logs").write_text("x")),
    "O10-benchmark-output-not-json": lambda tmp: ((tmp / "out").mkdir(), (tmp / "out" / "b.json").write_text("{x")),
}
"""What a case needs on disk before it runs, beyond the learnt files."""

HELD_LOCK = {"simulate-folder-locked"}
"""The cases run while this process holds the output folder's lock."""


def _run(script, argv, capsys):
    """Exit code and the lines of stderr of ``script``'s main(argv)."""
    try:
        code = SCRIPTS[script].main(argv)
    except SystemExit as stop:
        code = stop.code
    captured = capsys.readouterr()
    return code, captured.err.strip().splitlines(), captured.out


def _learnt_files(folder):
    for name, make in LEARNT.items():
        make(folder / name)


@pytest.mark.parametrize("case, script, argv, code, fragment", CASES, ids=[c[0] for c in CASES])
def test_a_case_ends_with_its_code_and_line(tmp_path, capsys, case, script, argv, code, fragment):
    _learnt_files(tmp_path)
    PREPARE.get(case, lambda tmp: None)(tmp_path)
    argv = [a.replace("{out}", str(tmp_path / "out")).replace("{dir}", str(tmp_path)) for a in argv]
    if case in HELD_LOCK:
        (tmp_path / "out").mkdir()
        with FolderLock(tmp_path / "out"):
            got, lines, out = _run(script, argv, capsys)
    else:
        got, lines, out = _run(script, argv, capsys)
    assert not any("Traceback" in line for line in lines), lines[-3:]
    assert got == code, lines[-3:]
    last = lines if code else out.strip().splitlines()   # a run that is done ends on stdout
    assert last and fragment in last[-1], last[-3:]
    assert len(last[-1]) < 400


def test_repeated_sets_apply_in_order_and_the_later_wins(tmp_path, capsys):
    code, lines, out = _run("simulate", [*_set("random_seed: 5\ntask: {grasp_sensitivity: 99}"),
                                         *_set("task: {grasp_sensitivity: 0.02}"), "--duration", "0",
                                         "--no-replay", "--output", str(tmp_path)], capsys)
    assert code == 0, lines
    assert "sensitivity 2 cm, seed 5)" in out


# --- results kept: the study cases, run on an instant pool ------------------

class _InstantPool(InstantPool):
    """Records the seeds it ran: seeds in ``failing`` end as errors, the
    others as trials that placed nothing."""

    ran, failing = [], set()

    def outcome(self, key, spec):
        _InstantPool.ran.append(spec.seed)
        failed = spec.seed in _InstantPool.failing
        row = spec_row(spec, key, "error" if failed else "ok", "instant failure" if failed else "")
        if not failed:
            row.update({name: 0 for name in RESULT_FIELDS[3:]}, wall_time=0.0)
        return TrialOutcome(row)


@pytest.fixture
def pool(monkeypatch):
    monkeypatch.setattr(runner, "LocalPool", _InstantPool)
    _InstantPool.ran, _InstantPool.failing = [], set()
    return _InstantPool


STUDY = ["--study", "paper", "--strategies", "random", "--sensitivities", "0.01", "--no-oracle", "--trials", "3",
         "--duration", "2", "--workers", "1", "--no-progress", "--no-logs", "--output"]


def _study(tmp_path, capsys):
    return _run("run_experiment", [*STUDY, str(tmp_path)], capsys)


def _swap_columns(text, first="seed", second="condition"):
    lines = [line.split(",") for line in text.splitlines()]
    i, j = lines[0].index(first), lines[0].index(second)
    for cells in lines:
        cells[i], cells[j] = cells[j], cells[i]
    return "\n".join(",".join(cells) for cells in lines) + "\n"


def _change_a_cell(text):
    lines = text.splitlines(keepends=True)
    lines[2] = lines[2].replace(",ok,", ",ok ,", 1)
    return "".join(lines)


DAMAGE = [
    # (id, how the file is damaged, the seeds run again, a fragment of stderr, a backup is kept)
    ("swapped-columns-read-by-header", _swap_columns, [], None, False),
    ("R11-a-nul-line-costs-that-line", lambda text: text + "\x00\x00\x00\n", [],
     "1 line of results.csv failed its check", True),
    ("a-nul-byte-inside-a-row", lambda text: text.replace(",ok,", ",o\x00,", 1), [0],
     "1 line of results.csv failed its check", True),
    ("a-changed-row-is-kept-aside", _change_a_cell, [1], "1 line of results.csv failed its check", True),
    ("a-torn-row", lambda text: text[:-40], [2], "1 line of results.csv failed its check", True),
]


@pytest.mark.parametrize("case, damage, rerun, fragment, backup", DAMAGE, ids=[d[0] for d in DAMAGE])
def test_a_damaged_results_file_costs_only_its_damaged_lines(tmp_path, capsys, pool, case, damage, rerun,
                                                             fragment, backup):
    assert _study(tmp_path, capsys)[0] == 0
    path = tmp_path / "results.csv"
    before = path.read_text()
    path.write_text(damage(before))
    damaged = path.read_bytes()
    pool.ran = []
    code, lines, _ = _study(tmp_path, capsys)
    assert code == 0, lines
    assert pool.ran == rerun
    assert sorted(r["seed"] for r in read_rows(path)) == [0, 1, 2]
    assert not (tmp_path / "results.csv.unreadable").exists()
    kept = tmp_path / "results.csv.damaged"
    assert kept.exists() == backup
    if backup:
        assert kept.read_bytes() == damaged
        assert any(fragment in line and "results.csv.damaged" in line for line in lines), lines


def test_a_study_with_a_failed_trial_exits_non_zero_and_names_it(tmp_path, capsys, pool):
    pool.failing = {1}
    code, lines, _ = _study(tmp_path, capsys)
    assert code == 1, lines
    assert "1 of 3 trials failed" in lines[-1] and "random 0.01 seed 1" in lines[-1], lines


def test_a_study_records_the_seed_that_ran(tmp_path, capsys, pool):
    scenario = tmp_path / "seeded.yaml"
    scenario.write_text("random_seed: 7\n")
    code, lines, _ = _run("run_experiment", [*STUDY, str(tmp_path), "--scenario", str(scenario)], capsys)
    assert code == 0, lines
    assert "random_seed: 0\n" in (tmp_path / "base_scenario.yaml").read_text()
    assert pool.ran == [0, 1, 2]


def _fig5_results(folder):
    """A results folder of a fig5 study of two trials (its plain CSV)."""
    specs = ConditionGrid(strategies=("random",), sensitivities=(0.01,), trials=2,
                          duration=2.0).fig5(("zero",), ("random",), oracle=False)
    rows = []
    for number, spec in enumerate(specs):
        row = spec_row(spec, f"id{number}")
        row.update({name: number for name in RESULT_FIELDS[3:]}, wall_time=1.0)
        rows.append(row)
    studies.write_trial_csv(rows, folder / "results.csv")


def test_report_only_never_rewrites_the_results_file(tmp_path, capsys):
    _fig5_results(tmp_path)
    path = tmp_path / "results.csv"
    path.write_text(path.read_text()[:-30])
    torn = path.read_bytes()
    code, lines, out = _run("run_experiment", ["--study", "fig5", "--report-only", "--results",
                                               str(tmp_path)], capsys)
    assert code == 0, lines
    assert path.read_bytes() == torn
    assert any("1 line of" in line and "left out of the report" in line for line in lines), lines
    assert "| random" in (tmp_path / "summary.md").read_text()


def test_a_trial_given_twice_is_counted_once(tmp_path, capsys):
    _fig5_results(tmp_path)
    path = tmp_path / "results.csv"
    header, first, _ = path.read_text().splitlines(keepends=True)
    path.write_text(header + first + first)
    code, lines, _ = _run("run_experiment", ["--study", "fig5", "--report-only", "--results", str(tmp_path)], capsys)
    assert code == 0, lines
    assert "(1 trials of 2 s per condition)" in (tmp_path / "summary.md").read_text()


def test_ctrl_c_during_an_inline_trial_abandons_it_and_runs_no_other(tmp_path, monkeypatch):
    calls = []

    def interrupted_trial(spec, base_yaml, keep_log):
        calls.append(spec.seed)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)   # the trial goes on; the signal's handler runs here
        return TrialOutcome(spec_row(spec, spec.key(base_yaml), "ok"))
    monkeypatch.setattr(runner, "run_one", interrupted_trial)
    specs = ConditionGrid(strategies=("random",), sensitivities=(0.01,), trials=3, duration=2.0).paper(oracle=False)
    with pytest.raises(KeyboardInterrupt):
        runner.run_trials(specs, progress=False, csv_path=tmp_path / "results.csv", scheduler="inline")
    assert calls == [0]
    assert read_rows(tmp_path / "results.csv") == []


# --- 5. the replay's memory and the hand-eye logs ---------------------------

def test_a_day_long_trial_with_the_replay_is_refused_with_the_arithmetic(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(simulate_command, "available_memory_mb", lambda: 16_000.0)
    code, lines, _ = _run("simulate", ["--duration", "86400", "--output", str(tmp_path), "--check"], capsys)
    assert code == 2 and len(lines) == 1, lines
    assert "--duration 86400 s with the replay" in lines[0] and "x 86400 s" in lines[0], lines
    assert "--no-replay" in lines[0]
    code, lines, _ = _run("simulate", ["--duration", "86400", "--no-replay", "--output", str(tmp_path), "--check"],
                          capsys)
    assert code == 0, lines


@pytest.mark.parametrize("content, reason", [
    (b"", "is empty"),
    (b"\x1f\x8b\x08\x00garbage", "is not whole gzip"),
    ("gzip:{not json", "is not JSON"),
])
def test_a_damaged_trial_log_is_named_and_counted(tmp_path, content, reason):
    import gzip
    if isinstance(content, str):
        content = gzip.compress(content[5:].encode())
    (tmp_path / "id0.json.gz").write_bytes(content)
    rows = [{"spec_id": "id0", "status": "ok", "condition": "random", "strategy": "random",
             "sensitivity": 0.01, "level": "zero", "seed": 0, "duration": 2.0}]
    reaches, missing, bases, damaged = studies.trial_reaches(rows, tmp_path)
    assert reaches == [] and missing == 0
    assert len(damaged) == 1 and "id0.json.gz" in damaged[0] and reason in damaged[0]


# --- the cases that need a process of their own -----------------------------

def _script_process(*argv, **options):
    return subprocess.Popen([sys.executable, str(REPOSITORY / "scripts" / argv[0]), *argv[1:]],
                            cwd=REPOSITORY, stderr=subprocess.PIPE, text=True, **options)


def _wait_for(path, seconds=60.0):
    """Until ``path`` exists, at most ``seconds``."""
    deadline = time.monotonic() + seconds
    while not path.exists() and time.monotonic() < deadline:
        time.sleep(0.1)


def test_sigterm_stops_simulate_with_130(tmp_path):
    process = _script_process("simulate.py", "--duration", "600", "--no-replay", "--output", str(tmp_path),
                              stdout=subprocess.PIPE)
    _wait_for(tmp_path / ".lock")   # taken just before the trial starts
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err[-500:]
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "simulate.py: stopped"


def test_a_closed_stdout_is_one_line_not_a_scheduler_error(tmp_path):
    read, write = os.pipe()
    os.close(read)
    process = _script_process("run_experiment.py", "--study", "paper", "--strategies", "random",
                              "--sensitivities", "0.01", "--no-oracle", "--trials", "1", "--duration", "1",
                              "--workers", "1", "--no-progress", "--no-logs", "--output", str(tmp_path),
                              stdout=write)
    os.close(write)
    _, err = process.communicate(timeout=300)
    assert process.returncode == 4, err[-500:]
    assert "--scheduler" not in err and "Traceback" not in err
    assert "stdout" in err.strip().splitlines()[-1]


def test_the_c_locale_is_named_when_pydrake_cannot_start(tmp_path):
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONCOERCECLOCALE": "0", "PYTHONUTF8": "0"}
    process = _script_process("simulate.py", "--check", "--output", str(tmp_path), env=env,
                              stdout=subprocess.PIPE)
    _, err = process.communicate(timeout=120)
    if process.returncode == 0:
        pytest.skip("pydrake starts under the C locale on this installation")
    assert process.returncode == 2, err[-500:]
    assert "locale" in err.strip().splitlines()[-1] and "C.UTF-8" in err.strip().splitlines()[-1]


def test_help_names_no_issue_and_gives_the_exit_codes(capsys):
    from gazedrake.command_line import EXIT_CODES_TEXT
    for name in ("simulate", "run_experiment", "learn_policy", "learn_observation_model"):
        with pytest.raises(SystemExit):
            SCRIPTS[name].main(["--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "issue" not in text.lower(), name
        assert " ".join(EXIT_CODES_TEXT.split()) in text, name
        if name == "simulate":
            assert "later --set wins" in text
