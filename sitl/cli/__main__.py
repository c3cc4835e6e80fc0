"""``python -m sitl.cli ...`` (the same as the ``sitl`` console command)."""

import sys

from sitl.cli import main

sys.exit(main())
