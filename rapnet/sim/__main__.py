"""``python -m rapnet.sim``: see :mod:`rapnet.sim.demo`."""

import sys

from rapnet.sim.demo import main

sys.exit(main())
