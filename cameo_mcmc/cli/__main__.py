"""``python -m cameo_mcmc.cli``."""

import sys

from . import main

sys.exit(main())
