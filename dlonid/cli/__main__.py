"""``python -m dlonid.cli``."""

from dlonid.cli import main

if __name__ == "__main__":
    main()
