"""``python -m autoop``: the ``autoop`` command (so that ``torchrun -m autoop train ...`` works)."""

import sys

from autoop.cli.main import main

sys.exit(main())
