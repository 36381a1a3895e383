"""Layer 1, FMU building and loading: the plant and controller FMUs from their C sources, the plant instance."""
