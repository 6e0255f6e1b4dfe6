"""``python -m simtwo_bridge``: the same as the ``simtwo-bridge`` command."""

import sys

from simtwo_bridge.cli import main

sys.exit(main())
