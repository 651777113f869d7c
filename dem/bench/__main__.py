"""``python -m dem.bench``: run the engine benchmark (:func:`dem.bench.cli.main`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
