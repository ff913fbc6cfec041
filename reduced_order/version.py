"""The package version, declared once: read by ``pyproject.toml`` (setuptools dynamic metadata),
the FMU builder (``modelDescription.xml`` and the FMU-unique package names) and ``--version``."""

__version__ = "0.1.0"
