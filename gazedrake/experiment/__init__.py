"""Studies of many trials: condition grids, parallel runs with resume,
statistics and reports.

The paper (section III, Fig. 5) compares gaze strategies by the number of
objects correctly placed in 5-minute trials, 15 trials per strategy, at
1 cm and 2 cm grasp sensitivity, with 95% confidence intervals and
two-tailed unpaired t-tests. The modules, by concern:

- ``specs``: ``TrialSpec``, ``ConditionGrid`` (the paper's comparison and
  sweeps), ``build_scenario`` (a spec's Scenario);
- ``worker``: ``run_one`` (one trial to one results row) and the local
  worker process;
- ``runner``: ``run_trials`` on local worker processes, in this process
  or on a Dask scheduler, with resume, crash recovery and a clean stop on
  Ctrl-C;
- ``study_registry``: every study a command can run (its grid, flags,
  output and result files) and ``study_runs``, which runs one and writes
  its reports (``scripts/run_experiment.py`` parses arguments over them);
- ``results_file``: the results CSV, safe against torn rows;
- ``statistics``: means and confidence intervals, Welch and paired tests,
  Holm-corrected over a study's family;
- ``report`` and ``figures``: the Markdown summary and the plots;
- ``studies``: the result files of the fig5, map and hand_eye studies and the goals study;
- ``hand_eye``: gaze and hand timing per reach from the trial logs.

The names below are importable from the package itself
(``gazedrake.experiment.run_trials``), each loaded from its module on first
use, so that importing one module (the trial's ``hand_eye.look_bases``,
say) does not import the statistics and their scipy.stats with it.
"""

import importlib

_EXPORTS = {
    **dict.fromkeys(("markdown_report", "write_markdown"), "report"),
    **dict.fromkeys(("COLUMNS", "read_rows"), "results_file"),
    "run_trials": "runner",
    **dict.fromkeys(("DEFAULT_DECISION_TIMES", "DEFAULT_FOV_VALUES", "DEFAULT_NOISE_VALUES", "ORACLE_CONDITION",
                     "PAPER_SENSITIVITIES", "PAPER_STRATEGIES", "SPEC_FIELDS", "ConditionGrid", "TrialSpec",
                     "build_scenario"), "specs"),
    **dict.fromkeys(("condition_stats", "mean_ci", "paired_tests", "welch_tests"), "statistics"),
    "run_one": "worker",
}
"""Package-level name -> the module of this package that defines it."""

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"gazedrake.experiment.{module}"), name)
