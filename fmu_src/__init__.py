"""The FMUs: their FMI 2.0 runtime (C, :mod:`fmu_src.runtime`), the slave base class, the slaves,
the builder, the checks and the null benchmark FMU.

Import the submodules directly (``fmu_src.fmu_builder``, ``fmu_src.checks``); this package
imports nothing on its own.
"""
