"""ccnord-usd: reproducible synthetic colour-constancy datasets of the CC-NORD kind.

Data flows one way: spec -> USD stage -> render backend -> images + ground truth
-> evaluation.  Importing the package registers the project's codeless USD
schemas (``schemas/``) before anything can use the schema registry.
"""

from __future__ import annotations

from ccnord_usd.version import __version__
from ccnord_usd.usd_schemas import register_schemas

register_schemas()

__all__ = ["__version__", "open_dataset", "register_schemas"]


def __getattr__(name: str):
    # Lazy: ``ccnord_usd.open_dataset`` imports the reader (and numpy) only when first used.
    if name == "open_dataset":
        from ccnord_usd.reader import open_dataset

        return open_dataset
    raise AttributeError(f"module 'ccnord_usd' has no attribute {name!r}")
