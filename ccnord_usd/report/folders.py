"""Where ``ccnord benchmark`` and ``ccnord stats`` write their reports: one folder per render folder.

* The default backend's RGB renders (``renders/vtk/``) keep ``DIR/reports/`` (today's layout: the demo,
  the README and every existing script read it there).
* Any other render folder ``renders/<name>/`` (another backend, ``blender``; a camera's raw images,
  ``vtk-spectral-<camera>``) writes ``DIR/reports/<name>/``.

So two backends' reports never share a folder.  A report file records the renders it describes in its
title (``benchmark.md``: ``# Colour-constancy benchmark: NAME (<name> renders)``; ``stats.md``:
``# Scene statistics: NAME (<name> canonical renders, ...)``); :func:`check_report_replaces_own` reads
that title before anything is computed and refuses to overwrite another render folder's report
(e.g. one a ``--backend blender`` run wrote into ``DIR/reports/`` before reports were kept per
backend) unless ``--force`` is given.
"""

from __future__ import annotations

import re
from pathlib import Path

from ccnord_usd.errors import InputError

#: The backend whose reports stay in ``DIR/reports/`` (the CLI's default ``--backend``).
DEFAULT_BACKEND = "vtk"

#: The render folder in the title line of a markdown report: ``(<name> renders)`` or
#: ``(<name> canonical renders, ...)``; the last such group of the line counts.
_TITLE_RENDERS = re.compile(r"\(([^()\s]+) (?:canonical )?renders[,)]")


def reports_folder(dataset_dir: str | Path, render_folder: str) -> Path:
    """The folder of the reports on ``DIR/renders/<render_folder>/``.

    Parameters
    ----------
    dataset_dir
        The dataset folder ``DIR``.
    render_folder
        The name of the folder under ``renders/`` (a backend's name, or ``<backend>-spectral-<camera>``).

    Returns
    -------
    pathlib.Path
        ``DIR/reports`` for :data:`DEFAULT_BACKEND`, ``DIR/reports/<render_folder>`` otherwise.
    """
    root = Path(dataset_dir) / "reports"
    return root if render_folder == DEFAULT_BACKEND else root / render_folder


def report_renders(markdown_path: str | Path) -> str | None:
    """The render folder named in the title line of a markdown report, or None.

    None when the file does not exist, cannot be read as UTF-8, or its first line names no renders.
    """
    try:
        with open(markdown_path, encoding="utf-8") as fh:
            first = fh.readline()
    except (OSError, UnicodeDecodeError):
        return None
    found = _TITLE_RENDERS.findall(first)
    return found[-1] if found else None


def check_report_replaces_own(dataset_dir: str | Path, render_folder: str, markdown_path: str | Path, force: bool) -> None:
    """Refuse to overwrite a report that describes another render folder's images.

    Parameters
    ----------
    dataset_dir
        The dataset folder ``DIR``.
    render_folder
        The render folder this run reports on.
    markdown_path
        The markdown report about to be written (``benchmark.md``, ``stats.md``; normally in
        :func:`reports_folder`).
    force
        Overwrite anyway (``--force``).

    Raises
    ------
    InputError
        One line naming the file, the renders it describes and where their reports belong, when the
        file exists, names other renders and ``force`` is false.  A file that names no renders passes.
    """
    if force:
        return
    path = Path(markdown_path)
    other = report_renders(path)
    if other is not None and other != render_folder:
        raise InputError(
            f"{path}: holds the report of the {other!r} renders, not of {render_folder!r} (their reports belong in "
            f"{reports_folder(dataset_dir, other)}/; move it there, or pass --force to overwrite it)"
        )
