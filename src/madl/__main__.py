"""``python -m madl``: the same command line as the ``madl`` script."""

from madl.cli.app import main

if __name__ == "__main__":
    main()
