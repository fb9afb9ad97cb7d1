"""``python -m firmware_bridge``: the same as the ``qolo-controller`` command."""

import sys

from firmware_bridge.cli import main

if __name__ == "__main__":
    sys.exit(main())
