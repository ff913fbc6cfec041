"""``python -m system_examples.cli``: the ``gyro-fmu`` command, the process ended by
:func:`system_examples.cli.run` (a Ctrl-C gives 130 up to the process's very end)."""

from . import run

run()
