"""Layer 4: model assembly, the time-stepping kernels, the quasi-static companion and results datasets."""
