"""``python -m replication.figures [--quick] [N ...]``: render figures from recorded data."""
import argparse
import sys

from .. import figures


def main(argv=None) -> int:
    numbers = figures.NUMBERS
    p = argparse.ArgumentParser(prog="python -m replication.figures",
                                description="Render the figures from the recorded logs "
                                            "(never simulates).")
    p.add_argument("numbers", nargs="*", type=int, metavar="N",
                   help=f"figure numbers (default: all of {list(numbers)})")
    p.add_argument("--quick", action="store_true", help="use the quick (test) data")
    args = p.parse_args(argv)
    for path in figures.render(args.numbers or list(numbers), quick=args.quick):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
