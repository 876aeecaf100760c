"""``python -m pneusid.rig regenerate --out DIR`` (same as ``pneusid rig regenerate``)."""

import argparse
import sys

from pneusid.cli.rig import _add_actions
from pneusid.errors import PneusidError


def _main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pneusid.rig",
                                     description="The simulated rig's command line.")
    _add_actions(parser)
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (PneusidError, FileExistsError) as exc:
        print(f"python -m pneusid.rig: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(_main())
