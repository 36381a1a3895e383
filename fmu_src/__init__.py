"""C sources of the TriRotorAttitude FMUs, shipped as package data (``trirotor._fmu_src``).

Nothing to import: ``trirotor.fmi.fmu_build`` compiles the files of this folder.
"""
