"""``python -m pneusid.rig regenerate --out DIR``: the same as ``pneusid rig regenerate``.

The twin's command line is the ``rig`` command of ``pneusid``: this entry point hands
its arguments to it, so the two cannot drift apart.
"""

import sys

from pneusid.cli import main


def _main(argv: list[str] | None = None) -> int:
    """Run ``pneusid rig`` on `argv` (default ``sys.argv[1:]``) and return the exit status."""
    return main(["rig", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(_main())
