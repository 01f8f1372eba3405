"""``ccnord verify``: regenerate a dataset from its manifest and compare byte for byte.

The manifest's spec is regenerated into a temporary folder; every generated file
(stages, assets, layers) and the manifest itself (less its ``renders`` section)
must be byte-identical to the folder's.  Rendered images listed in the manifest's
``renders`` section are checked against their recorded SHA-256.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from ccnord_usd.dataset import generate_dataset
from ccnord_usd.errors import InputError
from ccnord_usd.hashing import sha256_file
from ccnord_usd.manifest import MANIFEST_NAME, dependency_versions, dumps, load_manifest
from ccnord_usd.spec import DatasetSpec


@dataclass
class VerifyReport:
    """Outcome of a verification: files that differ, are missing, or are extra."""

    checked: int = 0
    differing: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    version_notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.differing and not self.missing

    def to_json(self) -> dict:
        return {"ok": self.ok, "checked": self.checked, "differing": self.differing, "missing": self.missing,
                "version_notes": self.version_notes}


def verify_dataset(dataset_dir: Path, *, quiet: bool = True) -> VerifyReport:
    """Regenerate ``dataset_dir`` from its manifest and compare every file."""
    d = Path(dataset_dir)
    manifest = load_manifest(d)
    try:
        spec = DatasetSpec.from_json(manifest["spec"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{d / MANIFEST_NAME}: malformed spec in manifest ({exc})") from exc
    report = VerifyReport()
    recorded = manifest.get("dependencies", {})
    for name, ver in dependency_versions().items():
        if recorded.get(name) != ver:
            report.version_notes.append(f"{name}: manifest has {recorded.get(name)}, running {ver}")

    with tempfile.TemporaryDirectory(prefix="ccnord-verify-") as tmp:
        fresh = generate_dataset(Path(tmp) / "dataset", spec, quiet=quiet, progress_label="verify").manifest
        fresh_root = Path(tmp) / "dataset"
        expected = fresh["files"]
        for rel in sorted(set(expected) | set(manifest["files"])):
            report.checked += 1
            ours = d / rel
            if not ours.is_file():
                report.missing.append(rel)
            elif rel not in expected or sha256_file(ours) != sha256_file(fresh_root / rel):
                report.differing.append(rel)
        report.checked += 1
        stripped = {k: v for k, v in manifest.items() if k != "renders"}
        if dumps(stripped) != dumps(fresh):
            report.differing.append(MANIFEST_NAME)

    for backend, record in sorted(manifest.get("renders", {}).items()):
        for rel, digest in sorted(record.get("images", {}).items()):
            report.checked += 1
            path = d / rel
            if not path.is_file():
                report.missing.append(rel)
            elif sha256_file(path) != digest:
                report.differing.append(rel)
    return report
