"""Layer 3, analysis: metrics and criteria of a trajectory, spectra, and ``evaluate`` (one run, judged)."""
