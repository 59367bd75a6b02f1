"""Layer 6: parameter studies over Monte Carlo cells, pairing of cells and runs to a target precision."""
