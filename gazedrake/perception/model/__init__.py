"""The observation model, learnt off-line: its cells and likelihoods and
the sweep that learns it."""
