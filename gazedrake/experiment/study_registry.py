"""The registry of studies: for each, the trials it runs, the flags it
takes, where its output goes and which small result files it writes.

``scripts/run_experiment.py`` is argument parsing over this registry and
``study_runs``; a new study is one ``Study`` entry here (its grid in
``specs``, its result files in ``studies`` if it has any), its test and
its page in the manual (docs/studies.md).
"""

import dataclasses as dc
from collections.abc import Callable
from pathlib import Path

from gazedrake.experiment import specs as study_specs
from gazedrake.experiment import studies
from gazedrake.experiment.specs import (
    DEFAULT_DECISION_TIMES,
    DEFAULT_FOV_VALUES,
    DEFAULT_NOISE_VALUES,
    PAPER_SENSITIVITIES,
    PAPER_STRATEGIES,
    ConditionGrid,
    TrialSpec,
)


@dc.dataclass(frozen=True)
class StudyRequest:
    """What a command asks of a study: the script's arguments, parsed and
    checked. None: the study's default."""

    trials: int
    duration: float = 300.0
    seed: int = 0
    strategies: tuple | None = None
    extra_strategies: tuple = ()
    no_oracle: bool = False
    sensitivities: tuple | None = None
    levels: tuple | None = None
    """A sweep's levels (``--values``)."""
    decision_times: tuple | None = None
    fovs: tuple | None = None
    noises: tuple | None = None
    detector: str | None = None
    results: Path | None = None
    """The folder of the small result files (default results/<study>)."""

    def grid(self, strategies=PAPER_STRATEGIES, sensitivities=PAPER_SENSITIVITIES) -> ConditionGrid:
        """The condition grid of this request, with the study's defaults
        where it names none."""
        return ConditionGrid(strategies=tuple(self.strategies or strategies),
                             sensitivities=tuple(self.sensitivities or sensitivities),
                             trials=self.trials, base_seed=self.seed, duration=self.duration)


@dc.dataclass(frozen=True)
class Study:
    """One study a command can run."""

    name: str
    specs: Callable[[StudyRequest, Callable[[], float]], list[TrialSpec]]
    """The trials of a request; the second argument gives the base
    scenario's vertical field of view (degrees) when a grid needs it."""

    flags: frozenset = frozenset()
    """The optional flags it takes (argument names; "report_only": its
    result files can be rewritten from its results.csv alone): any other
    study refuses them."""

    default_trials: int = 15
    write_results: Callable | None = None
    """``(rows, request, output folder or None, trials per condition) ->
    folder``: its small result files, into ``request.results`` or
    results/<name>; None: its files stay in the output folder."""

    figure: Callable | None = None
    """``(rows, request, output folder, trials per condition) -> path``:
    the figure of a study without result files."""

    output_name: str = ""
    """The folder under out/experiments it writes (default its name)."""

    summary_name: str = "summary.md"
    focal: dict | None = dc.field(default=None, compare=False)
    """The family of its tests (``statistics.family_tests``' ``focal``;
    None: ``statistics.FOCAL_COMPARISONS``)."""

    in_all: bool = False
    """Whether ``--study all`` runs it."""

    def results_folder(self, request: StudyRequest) -> Path:
        return request.results or Path("results") / self.name


_REGISTRY: dict[str, Study] = {}


def register_study(study: Study) -> Study:
    """Adds ``study``; a name taken is refused."""
    if study.name in _REGISTRY or study.name == "all":
        raise ValueError(f"study {study.name!r} is already registered")
    _REGISTRY[study.name] = study
    return study


def unregister_study(name: str) -> None:
    del _REGISTRY[name]


def study_names() -> tuple[str, ...]:
    """Every registered study, then "all"."""
    return (*_REGISTRY, "all")


def study(name: str) -> Study:
    """The registered study ``name``; ValueError naming the registered ones."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown study {name!r}; registered: {', '.join(_REGISTRY)}") from None


def chosen_studies(name: str) -> tuple[Study, ...]:
    """The studies ``--study name`` runs: that one, or for "all" every
    study marked ``in_all``."""
    if name == "all":
        return tuple(s for s in _REGISTRY.values() if s.in_all)
    return (study(name),)


def flag_users() -> dict[str, tuple[str, ...]]:
    """Optional flag -> the studies that take it ("all" with them when one
    of the studies "all" runs takes it)."""
    users = {}
    for entry in _REGISTRY.values():
        for flag in entry.flags:
            users.setdefault(flag, []).append(entry.name)
    for names in users.values():
        if any(study(n).in_all for n in names):
            names.append("all")
    return {flag: tuple(names) for flag, names in users.items()}


# --- the grids ------------------------------------------------------------

SWEEP_FACTORS = {"noise": "observation noise scale",
                 "fov": "vertical field of view (degrees)",
                 "decision_time": "decision time (s per decision)"}
"""The sweeps' factors as their figures name them."""


def _paper_specs(request: StudyRequest, _fov) -> list[TrialSpec]:
    strategies = tuple(dict.fromkeys(list(request.strategies or PAPER_STRATEGIES)
                                     + list(request.extra_strategies)))
    grid = dc.replace(request.grid(), strategies=strategies)
    return grid.paper(oracle=not request.no_oracle)


def _sweep_specs(build: Callable[[ConditionGrid, tuple], list[TrialSpec]], defaults):
    def specs(request: StudyRequest, _fov) -> list[TrialSpec]:
        return build(request.grid(sensitivities=(0.01,)), tuple(request.levels or defaults))
    return specs


def _fig5_specs(request: StudyRequest, _fov) -> list[TrialSpec]:
    return request.grid().fig5(request.decision_times, request.strategies, oracle=not request.no_oracle)


def _goals_specs(request: StudyRequest, _fov) -> list[TrialSpec]:
    return request.grid().goals(request.strategies)


def _learnt_specs(request: StudyRequest, _fov) -> list[TrialSpec]:
    return request.grid().learnt(request.strategies)


def _map_specs(request: StudyRequest, base_fov) -> list[TrialSpec]:
    grid = request.grid(sensitivities=study_specs.DEFAULT_MAP_SENSITIVITIES)
    return grid.map(tuple(request.fovs or study_specs.map_fovs(base_fov())),
                    tuple(request.noises or study_specs.DEFAULT_MAP_NOISES),
                    request.detector or study_specs.MAP_DETECTOR)


# --- the result files -----------------------------------------------------

def _length(request: StudyRequest, trials: int) -> str:
    return f"{trials} trials of {request.duration:g} s per condition"


def _fig5_results(rows, request, output, trials) -> Path:
    folder = study("fig5").results_folder(request)
    studies.write_fig5(rows, folder, f"Objects correctly placed ({_length(request, trials)})",
                       trial_csv=output is not None)
    return folder


def _learnt_results(rows, request, output, trials) -> Path:
    folder = study("learnt").results_folder(request)
    studies.write_fig5(rows, folder, f"The learnt gaze policy ({_length(request, trials)}, "
                       f"{study_specs.LEARNT_DETECTOR} detector)",
                       trial_csv=output is not None, focal=study("learnt").focal)
    return folder


def _map_results(rows, request, output, trials) -> Path:
    folder = study("map").results_folder(request)
    studies.write_map(rows, folder, f"Where reward-based gaze helps ({_length(request, trials)}, "
                      f"{request.detector or study_specs.MAP_DETECTOR} detector)",
                      log_dir=output / "logs" if output is not None else None, trial_csv=output is not None)
    return folder


def _goals_results(rows, request, output, trials) -> Path:
    folder = study("goals").results_folder(request)
    studies.write_goals(rows, folder, f"Arms that choose among goals ({_length(request, trials)})",
                        log_dir=output / "logs" if output is not None else None, trial_csv=output is not None)
    return folder


def _hand_eye_results(rows, request, output, trials) -> Path:
    folder = study("hand_eye").results_folder(request)
    studies.write_hand_eye(rows, output / "logs", folder, f"Hand-eye timing ({_length(request, trials)})")
    return folder


def _paper_figure(rows, request, output, trials) -> Path:
    from gazedrake.experiment.figures import plot_paper
    from gazedrake.experiment.statistics import condition_stats, family_tests
    figure = output / "objects_placed.png"
    plot_paper(condition_stats(rows), family_tests(rows), figure,
               f"Objects correctly placed ({trials} trials of {request.duration:g} s per bar)")
    return figure


def _sweep_figure(name: str):
    def figure(rows, request, output, trials) -> Path:
        from gazedrake.experiment.figures import plot_sweep
        from gazedrake.experiment.statistics import condition_stats
        path = output / f"{name}_sweep.png"
        plot_sweep(condition_stats(rows), path, SWEEP_FACTORS[name],
                   f"Objects placed vs {SWEEP_FACTORS[name]} ({trials} trials of {request.duration:g} s per point)")
        return path
    return figure


_RESULTS = frozenset({"results"})

for _study in (
    Study("fig5", _fig5_specs, frozenset({"no_oracle", "decision_times", "report_only"}) | _RESULTS,
          write_results=_fig5_results),
    Study("map", _map_specs, frozenset({"fovs", "noises", "detector", "report_only"}) | _RESULTS,
          default_trials=10, write_results=_map_results),
    Study("hand_eye", _fig5_specs, frozenset({"no_oracle", "decision_times"}) | _RESULTS,
          write_results=_hand_eye_results, output_name="fig5", summary_name="summary_hand_eye.md"),
    Study("goals", _goals_specs, frozenset({"report_only"}) | _RESULTS, write_results=_goals_results),
    Study("learnt", _learnt_specs, frozenset({"report_only"}) | _RESULTS, write_results=_learnt_results,
          focal=study_specs.LEARNT_FAMILY),
    Study("paper", _paper_specs, frozenset({"extra_strategies", "no_oracle"}), figure=_paper_figure, in_all=True),
    Study("noise", _sweep_specs(ConditionGrid.noise, DEFAULT_NOISE_VALUES), frozenset({"values"}),
          figure=_sweep_figure("noise"), in_all=True),
    Study("fov", _sweep_specs(ConditionGrid.field_of_view, DEFAULT_FOV_VALUES), frozenset({"values"}),
          figure=_sweep_figure("fov"), in_all=True),
    Study("decision_time", _sweep_specs(ConditionGrid.decision_time, DEFAULT_DECISION_TIMES),
          frozenset({"values"}), figure=_sweep_figure("decision_time"), in_all=True),
):
    register_study(_study)
del _study
