"""Layer 2, one run: input schedules, sensors, integrators, the controller in the loop, the Python master
and the compiled (native) engine."""
