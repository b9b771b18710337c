"""``python -m sim``: serve simulated servos on a pty (see :mod:`sim.cli`)."""

import sys

from sim.cli import main

sys.exit(main())
