"""Regenerate generatedSchema.usda and plugInfo.json from schema.usda.

Run ``python schemas/build_schema.py``; needs usd-core and jinja2.  usdGenSchema
leaves ``@PLUG_INFO_...@`` placeholders for a codeless library; they are filled
so the folder is a plug-in on its own (LibraryPath "", ResourcePath ".", Root ".").
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    subprocess.run([sys.executable, "-m", "pxr.Usd.usdGenSchema", str(HERE / "schema.usda"), str(HERE)], check=True)
    plug = HERE / "plugInfo.json"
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
