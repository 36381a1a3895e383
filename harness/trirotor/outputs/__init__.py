"""Layer 4, outputs: results folders, figures and reports of runs and sweeps."""
