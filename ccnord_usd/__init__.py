"""ccnord-usd: reproducible synthetic colour-constancy datasets of the CC-NORD kind.

Data flows one way: spec -> USD stage -> render backend -> images + ground truth
-> evaluation.  Importing the package registers the project's codeless USD
schemas (``schemas/``) before anything can use the schema registry.
"""

from __future__ import annotations

from ccnord_usd.version import __version__
from ccnord_usd.usd_schemas import register_schemas

register_schemas()

__all__ = ["__version__", "register_schemas"]
