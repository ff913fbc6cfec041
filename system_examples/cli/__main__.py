"""``python -m system_examples.cli``: the same as the ``gyro-fmu`` console script."""

import os
import sys

from . import main

status = main()
if status == 130:
    # Interrupted: leave at once with the status. Run with -m, CPython (3.11-3.13) ends a process
    # by SIGINT, whatever its exit status, once a KeyboardInterrupt has left code that exec() or
    # eval() ran from a string (dataclass, namedtuple and scipy.stats methods are made that way
    # at import), so a Ctrl-C during an import would otherwise end with -2, not 130.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)
sys.exit(status)
