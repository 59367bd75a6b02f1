"""Layer 7: fitting the random bed to measured stiffness records."""
