"""The ``ccnord`` command line.

Each sub-command lives in its own module under ``ccnord_usd.cli`` with a
``register(subparsers)`` function that adds its parser(s) and sets ``func`` (a
callable taking the parsed arguments and returning an exit code).  Modules
import heavy dependencies inside their functions so ``--help`` stays fast.

Exit codes: 0 success, 1 a check failed, 2 bad input.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from ccnord_usd.version import __version__

#: Sub-command modules, in the order ``ccnord --help`` lists them.
COMMAND_MODULES = (
    "ccnord_usd.cli.dataset",  # generate, verify, inspect
    "ccnord_usd.cli.illuminants",  # illuminants
    "ccnord_usd.cli.render",  # render, render-stage
    "ccnord_usd.cli.benchmark",  # benchmark
    "ccnord_usd.cli.export",  # export
    "ccnord_usd.cli.stats",  # stats (scene statistics, contact sheet)
    "ccnord_usd.cli.demo",  # demo (the README's main job)
    "ccnord_usd.cli.env",  # env (PXR_PLUGINPATH_NAME for other USD applications)
    "ccnord_usd.cli.package",  # package (one scene as .usdz)
    "ccnord_usd.cli.blend",  # export-blend (a stage as the Blender backend renders it)
    "ccnord_usd.cli.cameras",  # cameras, spectral-overlay (the spectral mode)
)


class _Parser(argparse.ArgumentParser):
    """argparse with exit code 2 and a one-line message for usage errors."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    parser = _Parser(prog="ccnord", description="Reproducible CC-NORD-style colour-constancy datasets as USD stages.")
    parser.add_argument("--version", action="version", version=f"ccnord-usd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # a command not built yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ccnord`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from ccnord_usd.cli_errors import run_command

    return run_command(args.command, args.func, args, argv)


if __name__ == "__main__":
    raise SystemExit(main())
