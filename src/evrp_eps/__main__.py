"""``python -m evrp_eps``: the ``evrp-eps`` command line."""

import sys

from evrp_eps.cli.main import main

sys.exit(main())
