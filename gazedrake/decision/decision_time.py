"""What a decision costs on the simulator clock, by name: the modes a
Scenario may give ``arbiter.decision_time``, declared here once. A plain
module, so that the scenario's schema and checks and the studies read the
names without importing the arbiter's Drake system (``decision.arbiter``
implements the modes)."""

ZERO = "zero"
"""Nothing: the clock does not see the decision."""

PAPER = "paper"
"""The paper's deterministic charge (section III): ``paper_decision_time``
for a strategy that deliberates, a strategy's own fixed fixation duration
for one that has it (Sprague and Ballard's), nothing for the others."""

MEASURED = "measured"
"""The wall-clock time of the strategy's computation."""

FIXED = "fixed"
"""``fixed_decision_time`` for every strategy alike."""

DECISION_TIME_MODES = (ZERO, PAPER, MEASURED, FIXED)
"""Every mode, in the order tables list them (see
``scenario.schema.ArbiterConfig.decision_time``)."""
