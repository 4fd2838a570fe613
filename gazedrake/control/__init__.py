"""Low-level control: the arms' option controllers, their policies, the gaze controller."""
