"""``python -m replication``: see :mod:`replication.cli`."""
import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
