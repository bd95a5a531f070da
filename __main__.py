"""``python -m auvtrack``: the command line (:func:`auvtrack.apps.cli.main`)."""

import sys

from .apps.cli import main

sys.exit(main())
