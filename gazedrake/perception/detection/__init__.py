"""Detection: what one fixation's image shows (the detectors, their
registry, the projection and the field of view)."""
