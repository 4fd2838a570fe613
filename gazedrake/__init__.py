"""gazedrake: task-driven gaze allocation for a two-armed humanoid on Drake."""
