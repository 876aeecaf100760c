"""``python -m pneusid``: the same as the ``pneusid`` command."""

import sys

from pneusid.cli import main

if __name__ == "__main__":
    sys.exit(main())
