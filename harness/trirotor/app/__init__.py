"""Layer 5, front ends: the ``trirotor`` command, compare, sweeps on Dask, the pytest plugin."""
