"""Every port against its authors' own code: the estimates stored in tests/data/reference_estimates.json.

The numbers were produced by ``tests/reference/make_reference_estimates.py``, which runs the
authors' MATLAB code in GNU Octave (``shared/tools/cc_reference``) on images that
``tests/reference/images.py`` rebuilds bit-identically here (the sha256 is checked first).
Each port is called as the benchmark calls it: the registry's function with its defaults on
the float32 image (white level 1).  The reference got ``255 * img`` (general_cc family,
weightedGE) or ``img`` (GI, MSGP, PCA, LSRS), which is the same input for the port's
saturation level 1.0 and absolute thresholds 0.95 / 0.0315 / 8/255.

Targets (issue 12), as the angular difference between the two unit estimates:

* gray_world, shades_of_gray, gray_edge_1, gray_edge_2, pca, lsrs: max <= 0.05 deg on clean images;
* grayness_index, msgp: median <= 0.05 deg and max <= 0.5 deg on clean images;
* weighted_gray_edge: max <= 0.05 deg (the level the port reached; its reference is a public copy
  of Gijsenij's weightedGE.m whose repository is not identified);
* noisy images (negative pixels): the project's one policy is general_cc's (signed values through
  linear steps, ``abs()`` where the reference takes it), so the general_cc family, Weighted
  Gray-Edge, PCA and LSRS are held to their clean targets against the reference run on the noisy
  image itself.  The reference GI and MSGP fail on negative pixels (log of a negative number);
  the ports take ``abs()`` of the input (the documented deviation), so they are compared with
  the reference run on ``abs(img)`` (``reference_preprocessed["abs"]``), with their clean targets.

Where the reference has no number (MSGP's endless mean shift, GI with 0 grey pixels on a
16x24 image, GI/MSGP on negatives) the port must still return a valid unit estimate.
"""

from __future__ import annotations

import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.constancy.registry import BUILTIN_METHODS
from tests.reference.images import build_image, image_sha256

DATA = Path(__file__).resolve().parent / "data" / "reference_estimates.json"
REFERENCE = json.loads(DATA.read_text())
IMAGES = {im["id"]: im for im in REFERENCE["images"]}

#: method -> (max deg, median deg) on clean images; noisy images use the same limits.
TARGETS: dict[str, tuple[float, float]] = {
    "gray_world": (0.05, 0.05),
    "shades_of_gray": (0.05, 0.05),
    "gray_edge_1": (0.05, 0.05),
    "gray_edge_2": (0.05, 0.05),
    "pca": (0.05, 0.05),
    "lsrs": (0.05, 0.05),
    "grayness_index": (0.5, 0.05),
    "msgp": (0.5, 0.05),
    # Measured 0.0000 deg max on every image with the port of 2026-12-16; held at the exact-family level.
    "weighted_gray_edge": (0.05, 0.05),
}
#: The full-size image is left to the methods with a Table I run time under 1 s (keeps the file fast).
SLOW_ON_FULL_SIZE = {"weighted_gray_edge"}
FULL_SIZE = [i for i, im in IMAGES.items() if im["shape"][0] * im["shape"][1] >= 965 * 1400]

#: Which reference a port's estimate on a noisy image is compared with (see the module docstring).
NOISY_REFERENCE = {"grayness_index": "abs", "msgp": "abs"}


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two RGB vectors in degrees (2 atan2 form: accurate near 0)."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    return math.degrees(2.0 * math.atan2(float(np.linalg.norm(a - b)), float(np.linalg.norm(a + b))))


@lru_cache(maxsize=None)
def image(image_id: str) -> np.ndarray:
    img = build_image(IMAGES[image_id]["regenerate"])
    img.setflags(write=False)
    return img


@lru_cache(maxsize=None)
def port_estimate(method: str, image_id: str) -> np.ndarray:
    return np.asarray(BUILTIN_METHODS[method].estimate(image(image_id)), dtype=np.float64)


def reference_for(method: str, im: dict) -> dict | None:
    """The stored reference result a port is compared with on this image (None: not run)."""
    if im["noisy"] and method in NOISY_REFERENCE:
        return im.get("reference_preprocessed", {}).get(NOISY_REFERENCE[method], {}).get(method)
    return im["reference"].get(method)


def test_reference_file_records_its_sources():
    """Every method's reference call, scaling and source (repository@commit:folder) are recorded."""
    assert REFERENCE["octave"].startswith("GNU Octave, version ")
    for method in TARGETS:
        meta = REFERENCE["methods"][method]
        assert meta["input"] in ("img255", "img01") and meta["call"] and meta["parameters"]
        assert "@" in meta["source"] or "repository not identified" in meta["source"], (method, meta["source"])
    kinds = {im["regenerate"].get("kind", im["regenerate"]["generator"]) for im in IMAGES.values()}
    assert {"black", "saturated", "flat", "noisy", "shaded", "rendered"} <= kinds
    assert any(im["noisy"] for im in IMAGES.values() if im["regenerate"]["generator"] == "rendered")
    assert any(im["shape"][:2] == [965, 1400] for im in IMAGES.values())


@pytest.mark.parametrize("image_id", sorted(IMAGES))
def test_image_rebuilds_bit_identically(image_id):
    """The image the reference numbers belong to is rebuilt exactly (else the numbers mean nothing)."""
    im = IMAGES[image_id]
    img = image(image_id)
    assert list(img.shape) == im["shape"] and img.dtype == np.float32
    assert image_sha256(img) == im["sha256"], f"{image_id}: rebuilt image differs from the one the reference ran on"


def _differences(method: str, noisy: bool) -> dict[str, float]:
    out = {}
    for image_id, im in IMAGES.items():
        if im["noisy"] != noisy or (method in SLOW_ON_FULL_SIZE and image_id in FULL_SIZE):
            continue
        ref = reference_for(method, im)
        if ref is None or "error" in ref:
            continue
        out[image_id] = angle_deg(port_estimate(method, image_id), ref["estimate"])
    return out


#: (method, noisy) pairs; MSGP has no noisy pair: its reference never finished on abs() of any noisy image
#: (endless mean shift), so only ``test_ports_valid_where_the_reference_fails`` covers it there.
CASES = [(m, False) for m in sorted(TARGETS)] + [(m, True) for m in sorted(TARGETS) if m != "msgp"]


@pytest.mark.parametrize(("method", "noisy"), CASES, ids=[f"{m}-{'noisy' if n else 'clean'}" for m, n in CASES])
def test_port_matches_authors_code(method, noisy):
    """Angular difference port vs. authors' code within the issue's targets (max and median)."""
    diffs = _differences(method, noisy)
    assert len(diffs) >= (3 if noisy else 10), (method, sorted(diffs))
    max_deg, median_deg = TARGETS[method]
    worst = sorted(diffs.items(), key=lambda kv: -kv[1])[:4]
    detail = ", ".join(f"{k} {v:.4f}" for k, v in worst)
    med = float(np.median(list(diffs.values())))
    assert max(diffs.values()) <= max_deg, f"{method}: max {max(diffs.values()):.4f} deg > {max_deg} ({detail})"
    assert med <= median_deg, f"{method}: median {med:.4f} deg > {median_deg} ({detail})"


def test_ports_valid_where_the_reference_fails():
    """Where the authors' code gives no number (hang, negatives, no grey pixel) the port still gives one."""
    failed = [(m, i) for i, im in IMAGES.items() for m, r in im["reference"].items() if "error" in r and m in TARGETS]
    assert failed, "the reference set should contain the reference's known failures"
    for method, image_id in failed:
        if method in SLOW_ON_FULL_SIZE and image_id in FULL_SIZE:
            continue
        e = port_estimate(method, image_id)
        assert e.shape == (3,) and np.isfinite(e).all() and (e >= 0).all(), (method, image_id, e)
        assert abs(float(np.linalg.norm(e)) - 1.0) < 1e-9, (method, image_id, e)
