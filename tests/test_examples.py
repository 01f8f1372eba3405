"""The committed example scenes are valid and equal a fresh generation."""

from __future__ import annotations

from pathlib import Path

from ccnord_usd.usd.validate import validation_errors
from ccnord_usd.verify import verify_dataset

EXAMPLES = Path(__file__).resolve().parent.parent / "stages" / "examples"


def test_example_dataset_verifies() -> None:
    report = verify_dataset(EXAMPLES / "dataset")
    assert report.ok, report.to_json()


def test_example_stages_validate() -> None:
    for stage in sorted((EXAMPLES / "dataset" / "stages").glob("*.usda")) + [EXAMPLES / "plane_point_light.usda"]:
        assert validation_errors(stage) == [], stage
