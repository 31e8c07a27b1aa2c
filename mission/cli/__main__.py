"""`python -m mission.cli` is `cosearch`."""

import sys

from mission.cli import main

sys.exit(main())
