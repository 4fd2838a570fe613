"""The humanoid: iCub v1 kinematic tables, the generated model, arm IK and gaze geometry."""
