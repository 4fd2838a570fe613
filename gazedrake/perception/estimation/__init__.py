"""Estimation: the 3-D estimates of what a fixation saw (triangulation
onto the table planes, with its noise model)."""
