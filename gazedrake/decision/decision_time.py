"""What a decision costs on the simulator clock, by name: the modes a
Scenario may give ``arbiter.decision_time``. A plain module, so that the
scenario's schema and checks read the names without importing the
arbiter's Drake system (``decision.arbiter`` implements the modes)."""

DECISION_TIME_MODES = ("measured", "fixed", "zero", "paper")
""""measured" (the strategy's wall-clock time), "fixed", "zero" and
"paper" (see ``scenario.schema.ArbiterConfig.decision_time``)."""
