"""Regenerate the schema plug-in (generatedSchema.usda, plugInfo.json) from schema.usda.

Run ``python schemas/build_schema.py``; needs usd-core and jinja2.  The source
``schemas/schema.usda`` stays here; the plug-in is written into the package,
``ccnord_usd/schemas/``, where it ships as package data (wheel, editable install
and checkout find it the same way).  usdGenSchema leaves ``@PLUG_INFO_...@``
placeholders for a codeless library; they are filled so the folder is a plug-in
on its own (LibraryPath "", ResourcePath ".", Root ".").
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
#: Where the generated plug-in goes (package data of ccnord_usd).
PLUGIN_DIR = HERE.parent / "ccnord_usd" / "schemas"


def main() -> int:
    subprocess.run([sys.executable, "-m", "pxr.Usd.usdGenSchema", str(HERE / "schema.usda"), str(PLUGIN_DIR)], check=True)
    plug = PLUGIN_DIR / "plugInfo.json"
    text = plug.read_text()
    for key, value in {
        "@PLUG_INFO_LIBRARY_PATH@": "",
        "@PLUG_INFO_RESOURCE_PATH@": ".",
        "@PLUG_INFO_ROOT@": ".",
    }.items():
        text = text.replace(key, value)
    plug.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
