"""The simulated world: the scene models, the ground-truth task and its system."""
