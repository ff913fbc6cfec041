"""FMI 2.0 compliance checks of a built FMU: fmpy's validator and fmutool's checkers."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

__all__ = ["fmpy_validate", "fmutool_check"]

_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def fmpy_validate(fmu_path: str | os.PathLike) -> list[str]:
    """Problems found by ``fmpy.validation.validate_fmu`` (the ``fmpy validate`` command).

    It checks the modelDescription.xml against the FMI schema, variable names, start values,
    causality/variability/initial combinations, units and the ModelStructure
    (Outputs, InitialUnknowns).

    Parameters
    ----------
    fmu_path : path
        The ``.fmu`` file.

    Returns
    -------
    list of str
        One message per problem; empty if the FMU is valid.
    """
    from fmpy.validation import validate_fmu

    return list(validate_fmu(str(fmu_path)))


def _fmutool_command() -> list[str]:
    exe = Path(sys.executable).with_name("fmutool")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("fmutool")
    if found:
        return [found]
    return [sys.executable, "-c",
            "from fmu_manipulation_toolbox.cli.fmutool import fmutool; fmutool()"]


def fmutool_check(fmu_path: str | os.PathLike, timeout: float = 120.0) -> tuple[bool, str]:
    """Run ``fmutool -input FMU -check`` (fmu-manipulation-toolbox).

    The check validates modelDescription.xml against the official FMI XSD and runs the
    toolbox's semantic checks (causality/variability/initial, start values, ModelStructure).

    Parameters
    ----------
    fmu_path : path
        The ``.fmu`` file.
    timeout : float
        Seconds before the check is abandoned.

    Returns
    -------
    ok : bool
        True if fmutool exited with status 0 and logged no error.
    report : str
        fmutool's output, without colour codes.
    """
    cmd = [*_fmutool_command(), "-input", str(Path(fmu_path).resolve()), "-check"]
    env = dict(os.environ, NO_COLOR="1")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    report = _ANSI.sub("", proc.stdout + proc.stderr)
    errors = [ln for ln in report.splitlines() if ln.startswith(("ERROR", "CRITICAL"))]
    return proc.returncode == 0 and not errors, report
