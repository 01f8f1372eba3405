"""``ccnord export DIR OUT --variants SPEC --format exr|png16 [--scenes A:B]``: images as files.

Materializes any subset of a rendered dataset (stored or derived variants, read through
:func:`ccnord_usd.open_dataset`) as one file per image at ``OUT/<scene>/<variant>.<ext>``, for
tools outside Python (e.g. MATLAB code that expects one linear image per file).

Formats
-------
``exr``
    The exact float32 pixels (bit-identical to ``ccnord render --materialize``'s pixels), with
    the ``ccnord:`` header attributes of :mod:`ccnord_usd.render.pipeline`.
``png16``
    16-bit RGB PNG of the *linear* values (no gamma): ``code = round(clip(v, 0, 1) * 65535)``,
    so ``v = code / 65535`` within half a step (7.6e-6); values below 0 (noise on black) become
    0 and values above 1 become 65535.  The generator's exposure keeps the canonical image in
    [0, 1]; the scale is written into the PNG's ``ccnord:scale`` text chunk ("1/65535").

Every file is written atomically (temporary name, then rename); a rerun skips files that exist
(resume after an interruption), and ``--force`` rewrites them.  An export that fails or is
interrupted (bad input met mid-way, Ctrl-C, SIGTERM) keeps its finished files and records them
(the rerun skips them), and leaves no temporary, no empty scene folder, and, when it finished no
file, no record and no folder it created.  An image with NaN or Inf values is refused before its
file is written (:meth:`ccnord_usd.reader.CCNordDataset.finite_image`: one line naming the stored
file the values came from).  ``OUT/export.json`` records what
was exported (format, variants, scenes, and the SHA-256 of every file); an export into a folder
whose ``export.json`` says another format or selection is refused without ``--force``.  The record
is written before the first image, so the rerun of a failed export resumes it; a folder holding
only the lock, ``.tmp-`` temporaries and empty folders counts as empty, any other file as a user's
(refused without ``--force``).

``--illuminant-map`` (issue 14) also writes each image's per-pixel ground truth (the reader's
``illuminant_map``, :mod:`ccnord_usd.render.mixing`) as ``OUT/<scene>/<variant>_illuminant_map.exr``
(float32 RGB EXR whatever the format; for a single-light image the constant light colour).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ccnord_usd.errors import InputError

if TYPE_CHECKING:
    from ccnord_usd.reader import CCNordDataset

FORMATS = {"exr": ".exr", "png16": ".png"}
PNG16_MAX = 65535
EXPORT_RECORD = "export.json"
#: Names inside OUT that do not make it "a folder of other files": the CLI's writer lock
#: (``ccnord_usd.lock``, taken on OUT before the command runs).
_OWN_NAMES = frozenset({".ccnord-lock"})


def png16_codes(image):
    """uint16 (H, W, 3) codes of a linear float image: ``round(clip(v, 0, 1) * 65535)``; NaN -> 0."""
    import numpy as np

    v = np.nan_to_num(np.asarray(image, dtype=np.float64), nan=0.0, posinf=1.0, neginf=0.0)
    return np.rint(np.clip(v, 0.0, 1.0) * PNG16_MAX).astype(np.uint16)


def write_png16(path: Path, image, text: dict[str, str] | None = None) -> None:
    """Write a linear image as a 16-bit RGB PNG (see the module docstring), atomically."""
    import io
    import zlib

    import numpy as np

    from ccnord_usd.atomic import atomic_write_bytes

    codes = png16_codes(image)
    h, w, _ = codes.shape
    raw = np.empty((h, 1 + w * 6), np.uint8)
    raw[:, 0] = 0  # filter type None per row
    raw[:, 1:] = codes.astype(">u2").view(np.uint8).reshape(h, w * 6)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return len(data).to_bytes(4, "big") + kind + data + (zlib.crc32(kind + data) & 0xFFFFFFFF).to_bytes(4, "big")

    buf = io.BytesIO()
    buf.write(b"\x89PNG\r\n\x1a\n")
    buf.write(chunk(b"IHDR", w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([16, 2, 0, 0, 0])))
    for key, value in sorted((text or {}).items()):
        buf.write(chunk(b"tEXt", key.encode("latin-1") + b"\x00" + value.encode("latin-1")))
    buf.write(chunk(b"IDAT", zlib.compress(raw.tobytes(), 6)))
    buf.write(chunk(b"IEND", b""))
    atomic_write_bytes(path, buf.getvalue())


def read_png16(path: Path):
    """The linear float64 values ``code / 65535`` of a 16-bit RGB PNG written by :func:`write_png16`."""
    import zlib

    import numpy as np

    data = Path(path).read_bytes()
    pos, idat, w, h = 8, b"", 0, 0
    while pos < len(data):
        n = int.from_bytes(data[pos:pos + 4], "big")
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h = int.from_bytes(body[:4], "big"), int.from_bytes(body[4:8], "big")
            if body[8] != 16 or body[9] != 2:
                raise InputError(f"{path}: not a 16-bit RGB PNG")
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + w * 6)
    if (raw[:, 0] != 0).any():
        raise InputError(f"{path}: filtered PNG rows are not supported by this reader")
    codes = raw[:, 1:].copy().view(">u2").reshape(h, w, 3).astype(np.float64)
    return codes / PNG16_MAX


def _holds_user_files(out_dir: Path) -> bool:
    """Whether ``out_dir`` holds anything but the CLI's lock, atomic temporaries and empty folders.

    Those are all an export leaves when it fails before its record (``export.json``) is written,
    so such a folder is written into without ``--force``; any other file is somebody's data.
    """
    from ccnord_usd.atomic import TMP_PREFIX

    for p in out_dir.rglob("*"):
        if p.is_dir() and not p.is_symlink():
            continue
        if p.parent == out_dir and p.name in _OWN_NAMES:
            continue
        if p.name.startswith(TMP_PREFIX) and p.is_file():
            continue
        return True
    return False


def export_dataset(
    dataset: str | Path,
    out: str | Path,
    *,
    variants: str = "all",
    fmt: str = "exr",
    scenes: str | None = None,
    backend: str = "vtk",
    force: bool = False,
    quiet: bool = False,
    passes: str | None = None,
    illuminant_map: bool = False,
) -> dict:
    """Write the selected images to ``out/<scene>/<variant>.<ext>`` (see the module docstring).

    Returns
    -------
    dict
        ``out``, ``format``, ``written``, ``skipped``, ``images`` and ``seconds``.

    Raises
    ------
    InputError
        For an unknown format, a bad selection or scene range, a dataset that cannot be read,
        an output that is a file, or an existing export of another kind (without ``force``).
    """
    import time

    from ccnord_usd.atomic import atomic_write_text, remove_stale_temporaries
    from ccnord_usd.reader import open_dataset
    from ccnord_usd.render.jobs import parse_variant_selection

    t0 = time.perf_counter()
    if fmt not in FORMATS:
        raise InputError(f"--format {fmt!r}: use exr or png16")
    parse_variant_selection(variants)
    ds = open_dataset(dataset, backend, variants=variants, scenes=scenes)
    if len(ds) == 0:
        raise InputError(f"{dataset}: --variants {variants!r}{' --scenes ' + scenes if scenes else ''} selects no image")
    out_dir = Path(out)
    out_created = not out_dir.exists()
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    resolved = out_dir.resolve()
    if resolved == ds.root or resolved == ds.root / "renders" or (ds.root / "renders") in resolved.parents:
        raise InputError(f"{out_dir}: export into the dataset folder or its renders/ is refused (choose another OUT)")
    wanted = {"format": fmt, "variants": variants, "scenes": scenes or ":", "backend": backend, "dataset": str(ds.root)}
    if illuminant_map:  # issue 14 (the key only when asked: other exports keep their record's bytes)
        wanted["illuminant_map"] = True
    record_path = out_dir / EXPORT_RECORD
    prior: dict = {}
    if record_path.is_file():
        try:
            prior = json.loads(record_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            prior = {}
        if {k: prior.get(k) for k in wanted} != wanted and not force:
            raise InputError(f"{record_path}: holds another export ({prior.get('format')}, --variants {prior.get('variants')!r}, "
                             f"--scenes {prior.get('scenes')!r}); use another OUT or --force")
    elif out_dir.is_dir() and _holds_user_files(out_dir) and not force:
        raise InputError(f"{out_dir}: not empty and not an export folder (use --force to write into it)")
    files: dict[str, str] = dict(prior.get("files", {})) if not force else {}
    if passes:  # every requested pass file exists before anything is written
        from ccnord_usd.render.passes import check_passes_rendered, parse_passes_option

        check_passes_rendered(ds.root / "renders" / backend, ds.scenes(), parse_passes_option(passes))
    removed = remove_stale_temporaries(out_dir) if out_dir.is_dir() else 0
    had_record = record_path.is_file()
    new_dirs = [out_dir / s for s in ds.scenes() if not (out_dir / s).exists()]

    def save_record() -> None:
        atomic_write_text(record_path, json.dumps({**wanted, "files": dict(sorted(files.items()))}, indent=1, sort_keys=True) + "\n")

    # The record goes first: an export that fails after its first file leaves a folder that its
    # rerun recognises (same selection: resumed) instead of "not an export folder".
    save_record()
    try:
        written, skipped = _write_files(ds, out_dir, fmt, backend, force, quiet, passes, illuminant_map, files, save_record)
    except BaseException:  # an error, Ctrl-C or SIGTERM: keep what is finished, remove what is not
        _tidy_failed_export(out_dir, new_dirs, save_record if (files or had_record) else None, out_created)
        raise
    save_record()
    return {"out": str(out_dir), "format": fmt, "images": len(ds), "written": written, "skipped": skipped,
            "temporaries_removed": removed, "seconds": round(time.perf_counter() - t0, 3)}


def _write_files(ds: CCNordDataset, out_dir: Path, fmt: str, backend: str, force: bool, quiet: bool, passes: str | None,
                 illuminant_map: bool, files: dict[str, str], save_record: Callable[[], None]) -> tuple[int, int]:
    """Write every selected image (then the illuminant maps and passes asked for) of ``ds`` into
    ``out_dir``, adding each finished file's SHA-256 to ``files``; returns ``(written, skipped)``.

    A file already there whose hash ``files`` holds is kept (resume) unless ``force``; the record is
    saved (``save_record``) every 64 written images.
    """
    from ccnord_usd.exr import write_exr
    from ccnord_usd.hashing import sha256_file
    from ccnord_usd.progress import progress
    from ccnord_usd.render.jobs import VariantSpec
    from ccnord_usd.render.pipeline import image_attributes

    ext = FORMATS[fmt]
    written = skipped = 0
    for entry in progress(ds.entries, total=len(ds), desc=f"export {fmt}", quiet=quiet):
        rel = f"{entry.scene}/{entry.variant}{ext}"
        path = out_dir / rel
        if not force and path.is_file() and files.get(rel) == sha256_file(path):
            skipped += 1
            continue
        image = ds.finite_image(entry)  # NaN/Inf refused before the file is written, naming the file it came from
        spec = VariantSpec(entry.variant, entry.rgb, entry.noise_variance or None, entry.noise_seed)
        attrs = image_attributes(entry.scene, spec, backend, "stored" if entry.file else "derived", {})
        attrs.pop("ccnord:options")
        if fmt == "exr":
            write_exr(path, image, attrs)
        else:
            write_png16(path, image, {**attrs, "ccnord:scale": f"1/{PNG16_MAX}", "ccnord:encoding": "linear"})
        files[rel] = sha256_file(path)
        written += 1
        if written % 64 == 0:  # resume record every 64 files (after a kill -9, files not in it are rewritten)
            save_record()
    if illuminant_map:  # issue 14: the per-pixel ground truth of every image, float32 EXR
        import numpy as np

        for entry in ds.entries:
            rel = f"{entry.scene}/{entry.variant}_illuminant_map.exr"
            path = out_dir / rel
            if not force and path.is_file() and files.get(rel) == sha256_file(path):
                skipped += 1
                continue
            spec = VariantSpec(entry.variant, entry.rgb, entry.noise_variance or None, entry.noise_seed)
            attrs = image_attributes(entry.scene, spec, backend, "illuminant_map", {})
            attrs.pop("ccnord:options")
            write_exr(path, np.ascontiguousarray(ds.illuminant_map(entry), dtype=np.float32), attrs)
            files[rel] = sha256_file(path)
            written += 1
    if passes:  # intrinsic passes, as EXR whatever the format (ccnord_usd.render.passes.export_passes)
        from ccnord_usd.render.passes import export_passes, parse_passes_option

        for scene in ds.scenes():
            w, s = export_passes(ds.root / "renders" / backend / scene, out_dir, scene, parse_passes_option(passes), files, force)
            written, skipped = written + w, skipped + s
    return written, skipped


def _tidy_failed_export(out_dir: Path, new_dirs: list[Path], save_record: Callable[[], None] | None, out_created: bool) -> None:
    """After a failed or interrupted export: finished files stay, nothing half-made does.

    ``save_record`` (None when this export finished no file and found no record) records the
    finished files, so the rerun skips them; otherwise the record is removed.  The scene folders in
    ``new_dirs`` (made by this run) are removed when empty, and ``out_dir`` too when this call
    created it and it is empty (under the CLI the lock removes a folder it created).  Temporaries are
    already gone (:func:`ccnord_usd.atomic.atomic_path` removes its own on any exception).  Clean-up
    errors (a full or read-only disk) are ignored: the original error is the one to report.
    """
    import contextlib

    with contextlib.suppress(OSError):
        if save_record is not None:
            save_record()
        else:
            (out_dir / EXPORT_RECORD).unlink(missing_ok=True)
    for d in [*new_dirs, *([out_dir] if out_created else [])]:
        with contextlib.suppress(OSError):
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()


def run(args: argparse.Namespace) -> int:
    info = export_dataset(args.dataset, args.out, variants=args.variants, fmt=args.format, scenes=args.scenes,
                          backend=args.backend, force=args.force, quiet=args.quiet or (args.json and not sys.stderr.isatty()),
                          passes=args.passes, illuminant_map=getattr(args, "illuminant_map", False))
    if args.json:
        print(json.dumps(info, sort_keys=True, indent=1))
    else:
        print(f"{info['images']} images: {info['written']} written, {info['skipped']} already there -> {info['out']} ({info['seconds']:.1f} s)")
    return 0


def register(subparsers) -> None:
    """Add ``export`` to the ``ccnord`` parser."""
    p = subparsers.add_parser(
        "export",
        help="write any subset of a rendered dataset as image files (EXR or 16-bit linear PNG)",
        description=(
            "Write the selected variants (stored or derived) of DIR/renders/BACKEND to OUT/<scene>/<variant>.<ext>: "
            "exr = the exact float32 pixels; png16 = round(clip(v, 0, 1) * 65535), linear (no gamma). "
            "Resumes (existing files are kept), atomic writes, --force to rewrite."
        ),
    )
    p.add_argument("dataset", metavar="DIR", help="dataset folder (rendered)")
    p.add_argument("out", metavar="OUT", help="output folder")
    p.add_argument("--variants", default="all", help="all | canonical | cluster | offctc | NAME, comma-separated (default all)")
    p.add_argument("--format", choices=tuple(FORMATS), default="exr", help="exr (default) or png16")
    p.add_argument("--scenes", default=None, metavar="A:B", help="scene indices A (inclusive) to B (exclusive); either may be empty")
    p.add_argument("--backend", default="vtk", help="which renders (default vtk)")
    p.add_argument("--passes", default=None, metavar="LIST",
                   help="also write these rendered intrinsic passes per scene (all or albedo,shading,depth,normals,instance,class) "
                        "as OUT/<scene>/<pass>.exr (always EXR)")
    p.add_argument("--illuminant-map", action="store_true",
                   help="also write each image's per-pixel ground-truth illuminant as OUT/<scene>/<variant>_illuminant_map.exr "
                        "(float32; multi-light datasets, docs/multilight.md)")
    p.add_argument("--force", action="store_true", help="rewrite existing files / write into a folder holding another export")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
