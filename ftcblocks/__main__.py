"""``python -m ftcblocks``: the same as the ``ftcblocks`` console command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
