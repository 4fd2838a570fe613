"""High-level decisions: the gaze values, strategies and arbiter."""
