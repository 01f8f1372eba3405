"""One scene as a single ``.usdz`` file (``ccnord package``): the stage, its sublayers, meshes and textures.

The package keeps the dataset's relative layout (``stages/scene_NNNNN.usda`` first, as USDZ wants the
root layer, then ``assets/...``), so no asset path is rewritten: the stage inside is byte-identical to
the dataset's, all variants stay, and ``../assets/...`` resolves inside the package.
"""

from __future__ import annotations

import os
from pathlib import Path

from ccnord_usd.atomic import atomic_path
from ccnord_usd.errors import InputError


def stage_dependencies(stage_path: Path) -> list[Path]:
    """The stage's root layer first, then every layer and asset it depends on (all variants), as absolute paths.

    Raises
    ------
    InputError
        If the stage is missing or unreadable, or a dependency does not resolve to a file.
    """
    from pxr import Sdf, UsdUtils

    import ccnord_usd  # noqa: F401  (schemas registered)

    p = Path(stage_path)
    if not p.is_file():
        raise InputError(f"{p}: no such stage")
    if Sdf.Layer.FindOrOpen(str(p)) is None:
        raise InputError(f"{p}: not a readable USD layer")
    layers, assets, unresolved = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(p)))
    if unresolved:
        raise InputError(f"{p}: {len(unresolved)} asset path(s) do not resolve, e.g. {unresolved[0]!r}")
    root = p.resolve()
    out = [root]
    for path in [Path(layer.realPath) for layer in layers] + [Path(a) for a in assets]:
        r = path.resolve()
        if r not in out:
            if not r.is_file():
                raise InputError(f"{p}: dependency {path} is not a file")
            out.append(r)
    return out


def package_stage(stage_path: Path, output: Path, *, force: bool = False) -> dict[str, object]:
    """Write ``stage_path`` and its dependencies into the USDZ ``output`` (atomically).

    Returns
    -------
    dict
        ``{"output": str, "files": [package paths, root layer first], "bytes": int}``.

    Raises
    ------
    InputError
        Bad stage (see :func:`stage_dependencies`), ``output`` not ending in ``.usdz``, or existing
        without ``force``.
    """
    from pxr import Sdf

    out = Path(output)
    if out.suffix.lower() != ".usdz":
        raise InputError(f"{out}: the package must end in .usdz")
    if out.exists() and not force:
        raise InputError(f"{out}: exists; pass --force to replace it")
    files = stage_dependencies(Path(stage_path))
    base = Path(os.path.commonpath([str(f.parent) for f in files]))
    names = [f.relative_to(base).as_posix() for f in files]
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        writer = Sdf.ZipFileWriter.CreateNew(str(tmp))
        for f, name in zip(files, names):
            if not writer.AddFile(str(f), name):
                writer.Discard()
                raise OSError(f"{out}: could not add {f}")
        if not writer.Save():
            raise OSError(f"{out}: could not write the package")
    return {"output": str(out), "files": names, "bytes": out.stat().st_size}
