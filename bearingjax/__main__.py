"""`python -m bearingjax`: the command line (see `bearingjax._cli`)."""

import sys

from ._cli import main

sys.exit(main())
