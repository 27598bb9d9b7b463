"""``python -m madl``: the same command line as the ``madl`` script."""

from madl.cli.guard import main

if __name__ == "__main__":
    main()
