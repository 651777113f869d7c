"""``python -m shake_cli``."""

import sys

from . import main

sys.exit(main())
