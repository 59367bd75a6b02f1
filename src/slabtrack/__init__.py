"""slabtrack."""
