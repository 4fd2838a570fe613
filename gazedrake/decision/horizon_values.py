"""Value of a look over each arm's next two gated decisions, unbiased (``reward_horizon``).

The paper's rule (eqs. 4-8, ``gaze_values``) values a look by the arm's next
decision only, with the belief as it is now, for one arm at a time, and
compares a 20-draw Monte Carlo V^p, maximised over candidates, with an exact
V^o. This module keeps its quantities (Q-MDP values of eq. 3, imaginary
observations of eq. 8, the search value) and changes four things, each from
the paper's own framework:

Decisions valued (the SMDP's horizon)
    A look is worth what it changes in the options the arms will choose.
    Each arm publishes (``messages.ArmOutlook``) the decision it faces next
    and the next one gated by a location after it, on the path where its
    options succeed: the container's release while it holds or is about to
    grasp an object, the next object's grasp (by the arm's own nearest-object
    rule on the memory as it is) otherwise. Each of these two gated decisions
    (``GatedDecision``) is valued; an ungated one (moveToContainer after a
    grasp, moveToObject after a release) is worth no look. The decision after
    the second is left out: later looks will serve it.

Timing: diffusion and discount
    The arm takes a decision with the belief it has then. The memory adds
    N(0, diffusion_std^2) to an entity unseen for each ``unseen_interval``
    (the paper's 1 cm per 3 s), so by a decision ``delay`` seconds away the
    belief has diffused ``floor((now + delay - last_diffused) / interval)``
    times without the look, ``floor((delay - look_delay) / interval)`` times
    after a look that sees the entity (its image, read ``look_delay`` = one
    fixation cycle from now, restarts the clock). Both branches add the same
    standard-normal draws Z to the particles, scaled by their own sigma
    (common random numbers). A look read after the decision is taken cannot
    change it: a moving arm's decision due sooner than ``look_delay`` is not
    valued; an idle arm decides again when the memory changes, so its
    decision counts as taken when the image is read. A gain that arrives
    ``delay`` seconds from now is worth ``gamma**delay`` of it, as eq. 1
    discounts an option of k seconds by gamma^k (gamma per second, the
    SMDP's 0.9).

One decision's gain, with common random numbers (``decision_gains``)
    Let p_bar be the no-look success probability at the decision (the
    diffused belief, aimed at its mean m0) and o* = argmax_o V(o; p_bar),
    V^o = V(o*; p_bar) (eq. 3). For each imaginary observation omega (drawn
    as eq. 8 draws them), p_omega is the look branch's success probability
    (the posterior, diffused, aimed at its own mean) and p0_omega the
    posterior weight of the no-look event: the no-look diffused particles,
    reweighted by omega, within reach of the same aim m0. The estimate is

        gain = mean_omega [ max_o V(o; p_omega) - V(o*; p0_omega) ].

    Because omega is drawn from the belief's predictive (a particle by
    weight, then the observation model), the posterior weight of any fixed
    event averages to its prior weight: E[p0_omega] = p_bar exactly, and
    V(o*; .) is linear in p (eq. 3), so E[V(o*; p0_omega)] = V^o. The
    estimate is therefore unbiased for eq. 5's V^p - V^o (eq. 6 minus the
    exact V^o), and its two terms are the look's two effects:
    max_o V(o; p_omega) - V(o*; p_omega) >= 0 on every draw, the value of
    changing the option (0 when no omega changes it), and
    V(o*; p_omega) - V(o*; p0_omega), the better aim of the re-targeted
    option. The control variate shares omega and Z with the look branch, so
    most of the sampling noise cancels; a candidate that does not see the
    entity gets exactly 0 (nothing changes), where the paper's V^p - V^o
    compares the noisy V^p with the exact V^o.

A look's value (``look_values``)
    Gaze is one resource shared by both arms: a look's value is the sum of
    its gains over every gated decision of every arm it informs (eq. 4 picks
    one arm; a look that serves both counts for both here).

Maximum over candidates, unbiased (``HorizonRewardStrategy``)
    The largest of several noisy estimates is biased upward (the winner's
    curse), and so is the paper's max_p V^p. The candidate is selected on one
    set of draws and valued on an independent held-out set (only that
    candidate is re-imagined): given the selection, the held-out value is
    unbiased for the selected candidate's true value, so a candidate with no
    true gain has zero expected value.

Search and fallback
    Search points add the paper-framework search value of ``gaze_values``
    (exact, as reward uses it) for each arm needing a search. Gaze goes to
    the selected candidate when its held-out value (look plus search) is
    positive and at least the best search value, else to the best search
    point when its search value is positive ("search"), else, as reward does,
    to the stalest search point ("fallback"). Each decision logs its
    ``basis``: "value" (the look has a value), "search" or "fallback".
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gazedrake.arm_model.qmdp import SuccessModel, option_values
from gazedrake.decision import gaze_values as gv
from gazedrake.messages import ArmOutlook
from gazedrake.perception.memory.particle_filter import EntityBelief
from gazedrake.task_model import ArmState

LOOK_BASES = ("value", "search", "fallback")
"""Why a ``reward_horizon`` look went where it did (the ``basis`` of its log)."""


@dataclasses.dataclass(frozen=True)
class GatedDecision:
    """A decision of one arm gated by ``entity_id``'s location, ``delay`` s from now."""

    side: str
    state: ArmState
    entity_id: int
    delay: float


def gated_decisions(arm: ArmOutlook, now: float, look_delay: float) -> list[GatedDecision]:
    """The arm's next decision (if gated) and the gated one after it that a
    look read ``look_delay`` from now can still inform (module docstring).
    An idle arm (``decision_at`` not after now) decides again when the
    image is read, and the decision after follows that one."""
    until_next = arm.decision_at - now
    if until_next <= 0.0:
        until_next = look_delay
    decisions = []
    if arm.entity_id >= 0 and until_next >= look_delay:
        decisions.append(GatedDecision(arm.side, arm.state, arm.entity_id, until_next))
    if arm.then_entity_id >= 0 and arm.then_state is not None:
        delay = until_next + arm.then_at - arm.decision_at
        decisions.append(GatedDecision(arm.side, arm.then_state, arm.then_entity_id, max(delay, look_delay)))
    return decisions


def diffusion_count(elapsed: float, interval: float) -> int:
    """How many unseen-diffusions the memory applies in ``elapsed`` seconds
    since the clock last restarted (``VisualMemory.advance_to``'s rule)."""
    return max(0, math.floor(elapsed / interval + 1e-9))


@dataclasses.dataclass(frozen=True)
class Diffusion:
    """The memory's unseen-diffusion rule and the time a look's image is read."""

    std: float
    interval: float
    look_delay: float

    def sigmas(self, belief: EntityBelief, now: float, delay: float) -> tuple[float, float]:
        """Diffusion std by the decision without the look and after a look that sees the entity."""
        without = diffusion_count(now + delay - belief.last_diffused, self.interval)
        after = diffusion_count(delay - self.look_delay, self.interval)
        return self.std * math.sqrt(without), self.std * math.sqrt(after)


def decision_gains(
    q: np.ndarray,
    decision: GatedDecision,
    belief: EntityBelief,
    fixations: np.ndarray,
    model,
    n_observations: int,
    success: SuccessModel,
    rng: np.random.Generator,
    sigmas: tuple[float, float],
    repeat: np.ndarray | None = None,
) -> np.ndarray:
    """Unbiased common-random-numbers gain (C,) of a look from each fixation
    (C, 3) that sees the entity, for one decision, undiscounted (module docstring).
    ``repeat`` (C, P): the pairs' ``gaze_values.repeat_weights``, when known."""
    fixations = np.atleast_2d(np.asarray(fixations, dtype=float))
    if fixations.shape[0] == 0:
        return np.zeros(0)
    keep = belief.weights > 0
    particles, prior = belief.particles[keep], belief.weights[keep]
    noise = rng.standard_normal(particles.shape)
    without = particles + sigmas[0] * noise
    aim = prior @ without
    success_without = success.probability(without - aim, belief.kind)   # per particle (P,)
    p_bar = float(np.clip(prior @ success_without, 0.0, 1.0))
    chosen = int(np.argmax(option_values(q, decision.state, p_bar)))
    imagined = gv.imagine_at(belief, fixations, model, n_observations, rng, repeat)
    after = imagined.particles + sigmas[1] * noise
    look = gv.ImaginedBeliefs(after, imagined.weights, imagined.weights @ after)
    p_look = gv.imagined_location_probability(look, success, belief.kind)
    p_same_event = np.clip(np.einsum("cmp,p->cm", imagined.weights, success_without), 0.0, 1.0)
    with_look = gv.best_value(q, decision.state, p_look)
    without_look = option_values(q, decision.state, p_same_event)[..., chosen]
    return (with_look - without_look).mean(axis=-1)


def look_values(problem, decisions: list[GatedDecision], candidates: np.ndarray,
                diffusion: Diffusion) -> np.ndarray:
    """Sum over ``decisions`` of gamma**delay times each decision's gain, for
    the candidate indices ``candidates`` (K,) of ``problem`` (a
    ``gaze_strategies.GazeProblem``): 0 where a candidate does not see the
    decision's entity, and each gain weighed by the probability that the
    look shows the entity whole (``seen_probability``: a look that does
    not changes nothing, so its gain is 0)."""
    candidates = np.asarray(candidates, dtype=int)
    values = np.zeros(candidates.size)
    for decision in decisions:
        seen = problem.seen_probability(decision.entity_id)[candidates]
        seeing = np.flatnonzero(seen > 0)
        if seeing.size == 0:
            continue
        belief = problem.belief(decision.entity_id)
        looks = candidates[seeing]
        gains = decision_gains(problem.q, decision, belief, problem.candidates[looks],
                               problem.model, problem.n_observations, problem.success.for_side(decision.side),
                               problem.rng,
                               diffusion.sigmas(belief, problem.time, decision.delay),
                               problem.repeat_weights(decision.entity_id)[looks])
        values[seeing] += problem.discount**decision.delay * seen[seeing] * gains
    return values


def search_values(problem) -> np.ndarray:
    """(S,): the search value of each search point summed over the arms (``gaze_values.search_value``)."""
    total = np.zeros(problem.search_points.shape[0])
    for arm in problem.arms:
        total += gv.search_value(problem.q, arm, *problem.search_inputs(arm),
                                 problem.new_entity_rate, problem.fixation_cycle_time, problem.discount)
    return total
