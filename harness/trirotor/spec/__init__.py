"""Layer 0, what users write: the strict schema base, signals, plugin loading, scenario and sweep files."""
