"""Layer 1: statistics of samples (plain and multi-fidelity estimators, bootstrap intervals); numpy/scipy only."""
