"""What the command-line tools share about their flags."""

from __future__ import annotations

import argparse
from collections.abc import Collection

__all__ = ["flags_given"]


def flags_given(
    parser: argparse.ArgumentParser, args: argparse.Namespace, dests: Collection[str]
) -> list[str]:
    """The flags (first option string, in the parser's order) among the destinations
    ``dests`` whose parsed values differ from their defaults: those a user gave."""
    given = [a for a in parser._actions if a.dest in dests and getattr(args, a.dest) != a.default]
    return [a.option_strings[0] for a in given]
