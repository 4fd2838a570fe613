# The paper's set-up (section III): 5-minute trials, 2 cm grasp sensitivity,
# a new object every 60 s and after every placement. Every field not named
# here takes its default from gazedrake/scenario/schema.py, which reproduces the
# paper; this file names the numbers the experiments vary.
random_seed: 0
task:
  grasp_sensitivity: 0.02
  seconds_per_trial: 300.0
arbiter:
  decision_time: measured
