"""Command line: ``calibkit COMMAND ...``; bad input exits 2, numerical failure 3, each with
one ``error:`` line on stderr and no traceback; an interrupt (Ctrl-C, SIGTERM) exits
128 + the signal number with one ``error:`` line.

This module stays light: the commands (and numpy, Pinocchio, ...) are imported only after
the interrupt handlers are in place, so Ctrl-C during start-up is handled too."""

from __future__ import annotations

import signal
import sys

from calibkit.cli.interrupts import SIGNALS, Interrupted, raise_interrupted


def main(argv: list[str] | None = None) -> int:
    """Run one command in this process (tests, scripts): the interrupt handlers are
    installed for the command and the previous ones restored afterwards."""
    return _run_with_handlers(argv, after=None)


def console() -> None:
    """Entry point of the ``calibkit`` console script: once the command has finished (its
    outputs written or discarded), a late Ctrl-C or SIGTERM is ignored while the process
    exits, so it cannot turn a finished run into a traceback."""
    sys.exit(_run_with_handlers(None, after=signal.SIG_IGN))


def _run_with_handlers(argv: list[str] | None, after) -> int:
    previous = {}
    try:
        for signum in SIGNALS:
            previous[signum] = signal.signal(signum, raise_interrupted)
    except ValueError:  # not the main thread: leave the handlers alone
        pass
    try:
        from calibkit.cli.early_workers import start_workers_early

        start_workers_early(sys.argv[1:] if argv is None else argv)
        from calibkit.cli.app import run

        return run(argv)
    except Interrupted as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 128 + exc.signum
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler if after is None else after)


if __name__ == "__main__":
    console()
