"""Everything a rendered image depends on: every layer and asset of a composed stage.

:func:`stage_dependencies` walks a stage file with ``UsdUtils.ComputeAllDependencies`` (every
sublayer, reference, payload and asset path, in every variant) and makes an unresolved or
unreadable dependency an :class:`~ccnord_usd.errors.InputError` naming the file, instead of USD's
warning and an image with the object missing.  :func:`composed_stage_sha256` is the digest the
render pipeline's resume key uses: a mesh or texture that changes (or is restored after a failed
render) changes the key, so the image is rendered again.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from ccnord_usd.errors import InputError
from ccnord_usd.hashing import sha256_file


@dataclass(frozen=True)
class StageDependencies:
    """The files a stage composes.

    Attributes
    ----------
    stage
        The stage file.
    files
        Every layer and asset file (the stage itself included), resolved, sorted, unique.
    """

    stage: Path
    files: tuple[Path, ...]


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Collect what C++ code writes to file descriptor 2 (USD's warnings) instead of showing it."""
    lines: list[str] = []
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, ValueError, OSError):
        yield lines
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())
    del fd


def safe_str(exc: BaseException) -> str:
    """``str(exc)``, or a replacement when the message itself cannot be decoded (USD errors about
    non-UTF-8 files raise UnicodeDecodeError from ``str``)."""
    try:
        return str(exc)
    except Exception:
        return f"{type(exc).__name__} (message not decodable: the file is probably not UTF-8 text)"


def _first_reason(text: str) -> str:
    text = " ".join(text.split())
    if " : '" in text:
        text = text.split(" : '", 1)[1].split("'", 1)[0]
    return text


def _find_unreadable_layer(stage: Path) -> str | None:
    """The first layer (depth first from ``stage``) that USD cannot open, or None."""
    from pxr import Sdf, Tf

    seen: set[str] = set()
    todo = [str(stage)]
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        try:
            layer = Sdf.Layer.FindOrOpen(path)
        except Tf.ErrorException:
            return path
        if layer is None:
            continue
        for dep in layer.GetCompositionAssetDependencies():
            todo.append(os.path.normpath(os.path.join(os.path.dirname(path), dep)) if not os.path.isabs(dep) else dep)
    return None


def stage_dependencies(stage_path: str | Path) -> StageDependencies:
    """Every layer and asset of ``stage_path``, all of them resolved and readable.

    Raises
    ------
    InputError
        For a missing stage, a layer or asset that does not resolve (the message names it and the
        stage), or a layer USD cannot read (corrupt, truncated).
    """
    from pxr import Sdf, Tf, UsdUtils

    import ccnord_usd  # noqa: F401  (registers the schemas)

    stage = Path(stage_path).resolve()
    if not stage.is_file():
        raise InputError(f"{stage}: no such stage")
    try:
        with _captured_stderr() as warnings:
            layers, assets, unresolved = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(stage)))
    except Tf.ErrorException as exc:
        where = _find_unreadable_layer(stage) or str(stage)
        raise InputError(f"{where}: unreadable USD layer used by {stage} ({_first_reason(safe_str(exc))})") from exc
    if unresolved:
        shown = ", ".join(sorted(str(u) for u in unresolved)[:3])
        raise InputError(f"{stage}: unresolved asset(s) {shown}{' ...' if len(unresolved) > 3 else ''} (missing file?)")
    files: set[Path] = {stage}
    for layer in layers:
        real = layer.realPath
        if real:
            files.add(Path(real).resolve())
    for asset in assets:
        p = Path(str(asset))
        if not p.is_file():
            raise InputError(f"{stage}: asset {p} is not a file")
        files.add(p.resolve())
    for p in files:
        if not p.is_file():
            raise InputError(f"{p}: layer of {stage} is missing")
    return StageDependencies(stage, tuple(sorted(files)))


def composed_stage_sha256(stage_path: str | Path) -> str:
    """SHA-256 over every dependency's path (relative to the stage's folder) and content hash.

    Independent of where the dataset folder lies (a copied dataset keeps its resume keys).
    """
    deps = stage_dependencies(stage_path)
    base = deps.stage.parent
    h = hashlib.sha256()
    for p in deps.files:
        rel = os.path.relpath(p, base).replace(os.sep, "/")
        h.update(rel.encode("utf-8", "surrogateescape") + b"\0" + sha256_file(p).encode("ascii") + b"\n")
    return h.hexdigest()


#: Largest radiant intensity (per channel, ``I * 2^exposure * color``) a stage may ask for: far
#: above any lamp (the generator writes about 1e1 to 1e3) and far below float32's 3.4e38, so every
#: backend's pixel arithmetic stays finite.
MAX_RADIANT_INTENSITY = 1e12


def check_light_values(stage_path: str | Path) -> None:
    """Refuse lights whose value reaching the pixels is not finite and non-negative.

    For every light of the composed stage (its current variant selections) the product
    ``intensity * 2**exposure * color`` is what a backend multiplies into the image: ``exposure
    = 200`` gives 1.6e60 (inf in float32, NaN pixels), ``intensity = -6`` a negative image.  Each
    factor may look valid on its own; the product is checked.

    Raises
    ------
    InputError
        Naming the stage, the light prim and the values.
    """
    import math

    from pxr import Tf, Usd, UsdLux

    import ccnord_usd  # noqa: F401

    path = Path(stage_path)
    try:
        with _captured_stderr():
            stage = Usd.Stage.Open(str(path), Usd.Stage.LoadNone)
    except Tf.ErrorException as exc:
        raise InputError(f"{path}: cannot open USD stage ({_first_reason(safe_str(exc))})") from exc
    if stage is None:
        raise InputError(f"{path}: cannot open USD stage")
    for prim in stage.Traverse():
        if not prim.HasAPI(UsdLux.LightAPI):
            continue
        light = UsdLux.LightAPI(prim)
        intensity = light.GetIntensityAttr().Get()
        exposure = light.GetExposureAttr().Get()
        color = light.GetColorAttr().Get()
        i = 1.0 if intensity is None else float(intensity)
        e = 0.0 if exposure is None else float(exposure)
        rgb = (1.0, 1.0, 1.0) if color is None else tuple(float(c) for c in color)
        where = f"{path}: light {prim.GetPath()}"
        if not all(math.isfinite(v) for v in (i, e, *rgb)):
            raise InputError(f"{where}: intensity {i:g}, exposure {e:g}, color {' '.join(f'{c:g}' for c in rgb)}: not finite")
        if i < 0 or min(rgb) < 0:
            raise InputError(f"{where}: negative intensity {i:g} or color ({' '.join(f'{c:g}' for c in rgb)}) would give a negative image")
        if e > 1000 or i * 2.0 ** e * max(rgb) > MAX_RADIANT_INTENSITY:
            raise InputError(f"{where}: intensity {i:g} * 2^exposure {e:g} * color is above {MAX_RADIANT_INTENSITY:g} "
                             "(the image would overflow to inf/NaN)")


def checked_stage_sha256(stage_path: str | Path) -> str:
    """:func:`composed_stage_sha256` after :func:`check_light_values`: what render calls before
    the first expensive step."""
    digest = composed_stage_sha256(stage_path)
    check_light_values(stage_path)
    return digest
