"""``python -m calibkit``: the command line, exiting with its status."""

from calibkit.cli import console

if __name__ == "__main__":
    console()
