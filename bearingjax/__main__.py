"""``python -m bearingjax``: the command line (see :mod:`bearingjax._cli`)."""

import sys

from ._cli import main

sys.exit(main())
