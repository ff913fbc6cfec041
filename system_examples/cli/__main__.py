"""``python -m system_examples.cli``: the same as the ``gyro-fmu`` console script."""

import sys

from . import main

sys.exit(main())
