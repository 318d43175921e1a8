"""``python -m coopdiag``: the command line (see :mod:`coopdiag.cli`)."""

import sys

from coopdiag_entry import main

if __name__ == "__main__":
    sys.exit(main())
