"""The arm's task model: the SMDP of Tables I/II and its learnt Q-values
(``smdp``), the Q-MDP option choice over a belief with the success model
it predicts grasps and releases with (``qmdp``), and the outcome rules
themselves (``outcomes``), which the world judges by. The world, the arms'
controllers and the gaze all read the arm's model from here."""
