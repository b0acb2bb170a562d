"""``python -m replication``: the command line (:mod:`replication.paper.cli`)."""
from .paper.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
