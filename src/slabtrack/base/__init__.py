"""Layer 0: errors, units, input-file embedding and canonical JSON -- no other slabtrack imports."""
