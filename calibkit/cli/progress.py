"""Progress bars on a terminal, none when the output is piped (tqdm's ``disable=None``).
Library functions take a ``progress(k)`` callback (k more units done); the commands pass
the bar's ``update``."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from tqdm import tqdm

from calibkit.interruption import raise_if_pending


@contextmanager
def progress_bar(description: str, total: int | None = None,
                 unit: str = "step") -> Iterator[Callable[[int], None]]:
    """A bar on stderr when it is a terminal; yields its ``update``."""
    with tqdm(total=total, desc=description, unit=unit, file=sys.stderr, disable=None,
              leave=False, dynamic_ncols=True) as bar:
        def update(done: int) -> None:
            raise_if_pending()  # an interrupt whose exception a callback dropped: stop now
            bar.update(done)

        yield update
