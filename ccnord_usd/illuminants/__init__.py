"""Illuminant catalogue: the paper's 18 k-means clusters over real datasets' illuminants and 7 off-locus lights.

Public API (used by the stage generator and the CLI)::

    from ccnord_usd.illuminants import load_catalogue, parse_illuminant_sources, Catalogue
    cat = load_catalogue()                      # built-in model, no external file
    cat = load_catalogue({"cube+": path, ...})  # real dataset files
    cat.scene_illuminants(dataset_seed, scene_index)  # 26 Illuminant records, VARIANT_NAMES order
    cat.manifest_record(); cat.table()

See docs/illuminants.md.
"""

from __future__ import annotations

from ccnord_usd.illuminants.catalogue import Catalogue, load_catalogue, parse_illuminant_sources
from ccnord_usd.illuminants.loaders import SOURCE_NAMES
from ccnord_usd.illuminants.types import VARIANT_NAMES, Illuminant

__all__ = ["Catalogue", "Illuminant", "SOURCE_NAMES", "VARIANT_NAMES", "load_catalogue", "parse_illuminant_sources"]
