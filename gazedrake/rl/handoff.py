"""The handoff of a gaze decision from the arbiter to a decider outside the
simulation (the Gymnasium environment's agent).

``ExternalStrategy`` is a gaze strategy whose answer comes from outside.
When the arbiter asks it for a decision it has no answer to, it raises
``DecisionRequested`` with the decision's ``GazeProblem``; the exception
unwinds the event clock's round (which applies nothing of a round that
did not finish) out of ``EventClock.AdvanceTo``. The decider answers
through the request and advances the clock again: the instant's rounds
run anew from the same state, the arbiter asks the same question, and
this time the strategy answers it. ``rl.environment`` says why this and
not a simulator thread.

``EXTERNAL_ENTRY`` is its registry entry. It is registered only while a
diagram that uses it is validated and built (``registered_strategy``):
outside the environment no one answers it, so a trial, a study or a
script must not be offered it.
"""

import functools

from gazedrake.decision.gaze_strategies import GazeChoice, GazeProblem, candidate_choice
from gazedrake.decision.strategies import StrategyEntry


class DecisionRequested(Exception):
    """A gaze decision awaits an answer from outside: ``problem`` is what
    the arbiter poses, ``answer(candidate)`` gives the index of the
    candidate fixation (into ``problem.candidates``) to look at."""

    def __init__(self, problem: GazeProblem, strategy: "ExternalStrategy"):
        super().__init__(f"gaze decision {problem.decision_count} at t = {problem.time:.3f} s awaits an answer "
                         "from outside the simulation (rl.handoff)")
        self.problem = problem
        self.answer = functools.partial(strategy.answer, problem.decision_count)


class ExternalStrategy:
    """Answers each decision with the candidate given from outside
    (``answer``), or asks for one (``DecisionRequested``). It weighs no
    imagined observation, so the "paper" decision time charges it
    nothing."""

    deliberates = False

    def __init__(self):
        self._answer = None
        """(decision count, candidate index) given for the next decision."""

    def answer(self, decision_count: int, candidate: int) -> None:
        """Sets the answer to decision ``decision_count``."""
        self._answer = (int(decision_count), int(candidate))

    def decide(self, problem: GazeProblem) -> GazeChoice:
        if self._answer is None:
            raise DecisionRequested(problem, self)
        decision_count, candidate = self._answer
        if decision_count != problem.decision_count:
            raise RuntimeError(f"an answer was given to gaze decision {decision_count}, "
                               f"but the arbiter asks decision {problem.decision_count}")
        if not 0 <= candidate < problem.candidates.shape[0]:
            raise ValueError(f"gaze decision {decision_count}: candidate {candidate} is not one of the "
                             f"{problem.candidates.shape[0]} candidates")
        self._answer = None
        return candidate_choice(problem, candidate, {"strategy": EXTERNAL_ENTRY.name})


EXTERNAL_ENTRY = StrategyEntry("external", ExternalStrategy,
                               "the action of a decider outside the simulation (the Gymnasium environment)",
                               in_fig5=False)
