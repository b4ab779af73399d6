"""The class of every calibkit command: click's, but an option that takes one value and is
given twice is a usage error (click keeps the last one silently: ``--noise N1 --noise N2``
simulated N2 alone)."""

from __future__ import annotations

from collections import Counter

import click


class CalibkitCommand(click.Command):
    """A click command that refuses a single-valued option given more than once."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        """click's parsing, after a check of the options' counts (click records each
        occurrence of an option in its parse order)."""
        _, _, order = self.make_parser(ctx).parse_args(args=list(args))
        for parameter, count in Counter(order).items():
            if isinstance(parameter, click.Option) and count > 1 and not (
                    parameter.multiple or parameter.count or parameter.is_flag):
                name = max(parameter.opts, key=len)
                raise click.UsageError(f"option '{name}' is given {count} times; it takes one "
                                       "value (the last one would win)", ctx=ctx)
        return super().parse_args(ctx, args)
