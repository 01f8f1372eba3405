""""Nothing is overwritten without ``--force``": the one rule, applied by every command that writes.

* ``generate``: a folder holding a dataset (:func:`ccnord_usd.dataset.generate_dataset`).
* ``render``: stored images made with other render options or another strategy
  (:func:`check_render_replaces_nothing`); resuming, adding variants or a different variant
  selection with the same options replaces nothing and needs no ``--force``.
* ``render-stage``, ``export``: an existing output file / a folder exported with other settings.
* ``illuminants --plot``: an existing plot file (:func:`check_new_file`).

Each refusal is one :class:`~ccnord_usd.errors.InputError` line naming the file and saying
``--force``.  (``benchmark`` and ``stats`` rewrite their own report files: they are derived from
the dataset and rewritten identically; a report of other renders is refused without ``--force``,
:mod:`ccnord_usd.report.folders`; see docs/reliability.md.)
"""

from __future__ import annotations

import json
from pathlib import Path

from ccnord_usd.errors import InputError


def check_new_file(path: str | Path, force: bool) -> None:
    """Refuse an existing ``path`` unless ``force``."""
    p = Path(path)
    if p.exists() and not force:
        raise InputError(f"{p}: exists (pass --force to overwrite it)")


def _stored_header(folder: Path) -> tuple[Path, dict] | None:
    from ccnord_usd.exr import read_exr

    for rec in sorted(folder.glob("scene_*/canonical.exr"))[:1] or sorted(folder.glob("scene_*/*.exr"))[:1]:
        try:
            return rec, read_exr(rec)[1]
        except InputError:
            return None
    return None


def check_render_replaces_nothing(dataset_dir: str | Path, backend: str, options: dict, strategy: str, force: bool) -> None:
    """Refuse a ``render`` whose images would replace stored ones made with other options.

    Compares the ``ccnord:options`` and ``ccnord:strategy`` header attributes of a stored image of
    ``renders/<backend>/`` with this run's.  A folder without stored images, or ``force``, passes.
    """
    if force:
        return
    folder = Path(dataset_dir) / "renders" / backend
    if not folder.is_dir():
        return
    found = _stored_header(folder)
    if found is None:
        return
    path, header = found
    new_opts = json.dumps(options, sort_keys=True, separators=(",", ":"))
    if "ccnord:options" not in header or "ccnord:strategy" not in header:
        raise InputError(f"{path}: a stored image without the ccnord:options / ccnord:strategy header (not written by "
                         "`ccnord render`, or damaged); this run would replace it (pass --force to re-render)")
    old_opts = str(header["ccnord:options"])
    old_strategy = str(header["ccnord:strategy"])
    if old_opts != new_opts or old_strategy != strategy:
        raise InputError(f"{path}: stored images were rendered with strategy {old_strategy} and options {old_opts}; "
                         f"this run asks for strategy {strategy} and options {new_opts} and would replace them "
                         "(pass --force to re-render them)")
