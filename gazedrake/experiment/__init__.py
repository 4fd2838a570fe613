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
"""

from gazedrake.experiment.report import markdown_report, write_markdown
from gazedrake.experiment.results_file import COLUMNS, read_rows
from gazedrake.experiment.runner import run_trials
from gazedrake.experiment.specs import (
                                        DEFAULT_DECISION_TIMES,
                                        DEFAULT_FOV_VALUES,
                                        DEFAULT_NOISE_VALUES,
                                        ORACLE_CONDITION,
                                        PAPER_SENSITIVITIES,
                                        PAPER_STRATEGIES,
                                        SPEC_FIELDS,
                                        ConditionGrid,
                                        TrialSpec,
                                        build_scenario,
)
from gazedrake.experiment.statistics import condition_stats, mean_ci, paired_tests, welch_tests
from gazedrake.experiment.worker import run_one

__all__ = [
    "COLUMNS", "DEFAULT_DECISION_TIMES", "DEFAULT_FOV_VALUES",
    "DEFAULT_NOISE_VALUES", "ORACLE_CONDITION",
    "PAPER_SENSITIVITIES", "PAPER_STRATEGIES", "SPEC_FIELDS",
    "ConditionGrid", "TrialSpec", "build_scenario", "condition_stats",
    "markdown_report", "mean_ci", "paired_tests", "read_rows", "run_one",
    "run_trials", "welch_tests", "write_markdown"]
