"""High-level decisions: the arm SMDP, Q-MDP option choice and gaze strategies."""
