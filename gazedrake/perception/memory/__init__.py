"""Memory: the beliefs about where things are (the particle filters, the
visual-memory system, the oracle's exact beliefs)."""
