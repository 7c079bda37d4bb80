"""``python -m calib`` is the same as the ``calib`` command."""

import sys

from calib.cli import main

sys.exit(main())
