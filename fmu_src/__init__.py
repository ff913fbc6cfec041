"""FMU infrastructure: pythonfmu slave base class, builder, checks and the null benchmark FMU.

Import the submodules directly (``fmu_src.fmu_builder``, ``fmu_src.checks``); this package
imports nothing on its own.
"""
