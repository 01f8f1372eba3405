"""Argument types shared by the sub-commands (argparse turns their errors into exit code 2)."""

from __future__ import annotations

import argparse
import re

MAX_EDGE_PX = 16384


def resolution(text: str) -> tuple[int, int]:
    """``"1400x965"`` -> (1400, 965); each edge in 1..16384."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 1400x965)")
    w, h = int(m.group(1)), int(m.group(2))
    if not (1 <= w <= MAX_EDGE_PX and 1 <= h <= MAX_EDGE_PX):
        raise argparse.ArgumentTypeError(f"resolution {w}x{h} out of range (1..{MAX_EDGE_PX} per edge)")
    return w, h


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"{value} must be >= {minimum}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _integer(text, 1)


def non_negative_int(text: str) -> int:
    """An integer >= 0."""
    return _integer(text, 0)


def scheduler_address(text: str) -> str:
    """``local`` or a Dask scheduler address ``tcp://HOST:PORT`` (checked for form only)."""
    from ccnord_usd.render.dask_executor import check_scheduler_address

    try:
        return check_scheduler_address(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def add_scheduler_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--scheduler ADDRESS`` (run the jobs on Dask instead of the local process pool)."""
    parser.add_argument(
        "--scheduler", type=scheduler_address, default=None, metavar="ADDRESS",
        help="run the jobs on Dask: 'local' starts a LocalCluster of --workers processes; tcp://HOST:PORT uses "
             "a running Dask scheduler whose workers see DIR on a shared filesystem (default: local process pool)",
    )
