"""Produce tests/data/reference_estimates.json: the authors' own estimates on a fixed image set.

Run outside the test suite (it needs GNU Octave and the authors' repositories; see
``tests/reference/README.md``)::

    CC_MIRROR_ROOT=/work/.mirror CC_REF_WGE=/tmp/wge_ref \\
        .venv/bin/python tests/reference/make_reference_estimates.py [--render] [--msgp-timeout 60]

Steps:

1. (``--render``) Generate and render the reference scene with the project's CLI
   (``ccnord generate`` + ``ccnord render --backend vtk``) in a scratch folder,
   store its canonical EXR in ``tests/data`` (refusing to replace a different
   one unless ``--replace-render``), and check that every selected variant derived
   by :func:`tests.reference.images.rendered_image` is bit-identical to the
   variant ``ccnord render`` wrote.  Without ``--render`` the rendered specs of the
   existing JSON are reused.
2. Build every image (:func:`tests.reference.images.build_image`), write it as
   float32 ``.npy`` to the scratch folder, run the harness
   ``run_reference.sh`` (one Octave process for everything but MSGP, MSGP per image
   under ``--msgp-timeout``), and collect its JSON lines.
3. Write the JSON: per image its id, how to rebuild it, its sha256, a few
   properties, and per method the unit estimate or the reference's error;
   per method the reference call, its parameters, the input scaling and the
   source (repository@commit:folder); the Octave and image-package versions.

Only numbers are stored: the authors' code stays in their repositories.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))

from tests.reference.images import (  # noqa: E402
    DATA_DIR,
    RENDER_FILE,
    build_image,
    image_sha256,
    rendered_image,
    synthetic_specs,
)

HARNESS = Path(os.environ.get("CC_REF_HARNESS", "/work/shared/tools/cc_reference/run_reference.sh"))
OUT_JSON = DATA_DIR / "reference_estimates.json"

#: The reference scene: ``ccnord generate DIR --scenes 1 --seed 12 --resolution 176x121 --generator-version 0.1.0``.
RENDER_SEED, RENDER_SCENES, RENDER_RESOLUTION, RENDER_SCENE = 12, 1, "176x121", "scene_00000"
GENERATOR_VERSION = "0.1.0"
#: Variants used: clean ones of three families and the noisy ones (the first two in the file).
CLEAN_VARIANTS = ("canonical", "cluster_00", "cluster_07", "offctc_01")

METHODS = (
    "gray_world", "shades_of_gray", "max_rgb", "gray_edge_1", "gray_edge_2", "weighted_gray_edge",
    "grayness_index", "msgp", "pca", "lsrs",
)

#: What the harness's driver.m calls, with which parameters and input scaling (white level V = 1).
METHOD_CALLS: dict[str, dict[str, object]] = {
    "gray_world": {"call": "general_cc(I,0,1,0)", "input": "img255", "parameters": {"njet": 0, "p": 1, "sigma": 0}},
    "shades_of_gray": {"call": "general_cc(I,0,5,0)", "input": "img255", "parameters": {"njet": 0, "p": 5, "sigma": 0}},
    "max_rgb": {"call": "general_cc(I,0,-1,0)", "input": "img255", "parameters": {"njet": 0, "p": "inf", "sigma": 0}},
    "gray_edge_1": {"call": "general_cc(I,1,5,2)", "input": "img255", "parameters": {"njet": 1, "p": 5, "sigma": 2}},
    "gray_edge_2": {"call": "general_cc(I,2,5,2)", "input": "img255", "parameters": {"njet": 2, "p": 5, "sigma": 2}},
    "weighted_gray_edge": {"call": "weightedGE(I,10,5,2)", "input": "img255",
                           "parameters": {"kappa": 10, "p": 5, "sigma": 2, "iterations": 10, "stop_deg": 0.05}},
    "grayness_index": {"call": "GPconstancy_GI(I,param)", "input": "img01",
                       "parameters": {"npre_percent": 0.1, "delta": 1e-4, "mask": "max>=0.95 | sum<=0.0315",
                                      "numGPs": "floor(0.1*H*W/100)"}},
    "msgp": {"call": "GPconstancy_meanshift(I,numGPs,mask,0.1,'flatangle',true)", "input": "img01",
             "parameters": {"npre_percent": 1.0, "bandwidth": 0.1, "kernel": "flatangle",
                            "mask": "max>=0.95 | sum<=8/255", "numGPs": "floor(1*H*W/100)"}},
    "pca": {"call": "illuminantEstimator(I,0,3.5)", "input": "img01", "parameters": {"percent": 3.5, "mask": "none"}},
    "lsrs": {"call": "spatial_adaption_edge(I,100); e=sum(I)./sum(R)", "input": "img01",
             "parameters": {"patch_size": 100, "effective_block": 101}},
}
#: Candidate policies for the negative pixels of noisy images (stored as ``reference_preprocessed``).
PREPROCESS = {
    "abs": lambda img: np.abs(img),  # what general_cc.m does itself
    "clip0": lambda img: np.maximum(img, np.float32(0.0)),
}
WGE_SOURCE = "public copy of Gijsenij's weightedGE.m and compute_spvar.m (repository not identified)"


def log(msg: str) -> None:
    print(f"make_reference_estimates: {msg}", file=sys.stderr, flush=True)


def ccnord(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "ccnord_usd", *args], check=True, cwd=REPO)


def render_specs(work: Path, replace: bool) -> list[dict]:
    """Render the reference scene, store its canonical EXR, and return the rendered specs (checked)."""
    from ccnord_usd.exr import read_exr

    ds = work / "dataset"
    shutil.rmtree(ds, ignore_errors=True)  # a scratch folder: always a fresh dataset and render
    ccnord("generate", str(ds), "--scenes", str(RENDER_SCENES), "--seed", str(RENDER_SEED),
           "--resolution", RENDER_RESOLUTION, "--generator-version", GENERATOR_VERSION, "-q")
    ccnord("render", str(ds), "--backend", "vtk", "--workers", "1", "--materialize")
    folder = ds / "renders" / "vtk" / RENDER_SCENE
    fresh = folder / "canonical.exr"
    stored = DATA_DIR / RENDER_FILE
    fresh_img = read_exr(fresh)[0]
    if stored.exists():
        old = read_exr(stored)[0]
        if image_sha256(old) != image_sha256(fresh_img):
            if not replace:
                raise SystemExit(f"{stored}: differs from a fresh render (renderer changed?); --replace-render to replace")
            log(f"replacing {stored} (fresh render differs)")
            shutil.copyfile(fresh, stored)
        else:
            log(f"{stored}: a fresh render is pixel-identical")
    else:
        DATA_DIR.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fresh, stored)
    versions = json.loads((ds / "renders" / "vtk" / "images.json").read_text())["backend_versions"]
    rows = {r["variant"]: r for r in csv.DictReader(open(ds / "renders" / "vtk" / "ground_truth.csv")) if r["scene"] == RENDER_SCENE}
    base = tuple(float(rows["canonical"][c]) for c in "rgb")
    noisy = [v for v, r in rows.items() if float(r["noise_variance"] or 0) > 0][:2]
    specs = []
    for v in (*CLEAN_VARIANTS, *noisy):
        r = rows[v]
        var = float(r["noise_variance"] or 0)
        spec = {
            "generator": "rendered", "file": RENDER_FILE, "variant": v,
            "base_rgb": list(base), "rgb": [float(r[c]) for c in "rgb"],
            "noise_variance": var, "noise_seed": int(r["noise_seed"]) if var > 0 else None,
            "noisy": var > 0,
            "render": {"generate": f"ccnord generate DIR --scenes {RENDER_SCENES} --seed {RENDER_SEED} "
                                   f"--resolution {RENDER_RESOLUTION} --generator-version {GENERATOR_VERSION}",
                       "render": "ccnord render DIR --backend vtk --workers 1 --materialize",
                       "scene": RENDER_SCENE, "backend_versions": versions},
        }
        derived = rendered_image(spec)
        written = read_exr(folder / f"{v}.exr")[0]
        if image_sha256(derived) != image_sha256(written):
            raise SystemExit(f"derived {v} differs from the rendered {folder / (v + '.exr')}")
        spec["id"] = f"render_s{RENDER_SEED}_{v}_{RENDER_RESOLUTION}"
        specs.append(spec)
    log(f"rendered variants {[s['variant'] for s in specs]}: derived images identical to ccnord render's")
    return specs


def octave_versions(work: Path) -> str:
    """Octave's and the image package's versions (run in ``work``: Octave may leave an octave-workspace file)."""
    octave = os.environ.get("OCTAVE", "octave-cli")
    v = subprocess.run([octave, "--version"], capture_output=True, text=True, cwd=work).stdout.splitlines()[0]
    pkgv = subprocess.run([octave, "--no-gui", "--norc", "-q", "--eval",
                           "pkg load image; l = pkg('list'); for k = 1:numel(l), "
                           "if strcmp(l{k}.name, 'image'), disp(l{k}.version); end; end"],
                          capture_output=True, text=True, cwd=work).stdout.strip()
    return f"{v}; octave-image {pkgv}"


def run_harness(paths: list[Path], msgp_timeout: int) -> list[dict]:
    cmd = ["bash", str(HARNESS), "--methods", ",".join(METHODS), "--white-level", "1.0",
           "--msgp-timeout", str(msgp_timeout), *map(str, paths)]
    log("running " + " ".join(cmd[:8]) + f" ... ({len(paths)} images)")
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=paths[0].parent)
    lines = [json.loads(x) for x in proc.stdout.splitlines() if x.startswith("{")]
    if proc.returncode != 0:
        log(f"harness exit status {proc.returncode}; stderr tail:\n{proc.stderr[-2000:]}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--render", action="store_true", help="re-render the reference scene (else reuse the JSON's specs)")
    ap.add_argument("--replace-render", action="store_true", help="replace a stored render that a fresh one differs from")
    ap.add_argument("--msgp-timeout", type=int, default=60, help="seconds per image for the reference MSGP")
    ap.add_argument("--work", type=Path, help="scratch folder (default: a temporary one)")
    ap.add_argument("--out", type=Path, default=OUT_JSON)
    args = ap.parse_args(argv)
    if not os.environ.get("CC_REF_WGE"):
        log("CC_REF_WGE unset: weighted_gray_edge gets no reference numbers")
    work = args.work or Path(tempfile.mkdtemp(prefix="ccref_"))
    work.mkdir(parents=True, exist_ok=True)
    if args.render:
        rendered = render_specs(work, args.replace_render)
    else:
        old = json.loads(args.out.read_text())
        rendered = [im["regenerate"] | {"id": im["id"]} for im in old["images"] if im["regenerate"]["generator"] == "rendered"]
    specs = synthetic_specs() + rendered
    images, paths = [], []
    extra: dict[str, tuple[str, str]] = {}
    for spec in specs:
        img = build_image(spec)
        path = work / f"{spec['id']}.npy"
        np.save(path, img)
        paths.append(path)
        if spec.get("noisy"):
            # The reference GI and MSGP fail on negative pixels: also run every reference on the two
            # candidate policies for negatives, so that a port's documented policy has numbers to match.
            for policy, pre in PREPROCESS.items():
                p2 = work / f"{spec['id']}__{policy}.npy"
                np.save(p2, pre(img))
                extra[str(p2)] = (spec["id"], policy)
        m = img.max(axis=2)
        images.append({
            "id": spec["id"],
            "regenerate": {k: v for k, v in spec.items() if k != "id"},
            "sha256": image_sha256(img),
            "shape": list(img.shape), "dtype": "float32",
            "noisy": bool(spec.get("noisy", False)),
            "properties": {
                "negative_pixel_fraction": round(float((img.min(axis=2) < 0).mean()), 6),
                "black_pixel_fraction": round(float((m == 0).mean()), 6),
                "clipped_pixel_fraction": round(float((m >= 1.0).mean()), 6),
                "max": float(img.max()), "min": float(img.min()),
            },
            "reference": {},
        })
        if spec.get("noisy"):
            images[-1]["reference_preprocessed"] = {policy: {} for policy in PREPROCESS}
    by_path = {str(p): im["reference"] for p, im in zip(paths, images)}
    by_id = {im["id"]: im for im in images}
    for p2, (iid, policy) in extra.items():
        by_path[p2] = by_id[iid]["reference_preprocessed"][policy]
    sources: dict[str, str] = {}
    for line in run_harness([*paths, *map(Path, extra)], args.msgp_timeout):
        target = by_path.get(line["image"])
        if target is None:
            continue
        meth = line["method"]
        if "error" in line:
            target[meth] = {"error": line["error"]}
        else:
            target[meth] = {"estimate": line["estimate"], "seconds": round(float(line["seconds"]), 4)}
            sources.setdefault(meth, line["source"])
    methods = {}
    for meth in METHODS:
        src = sources.get(meth, "")
        if meth == "weighted_gray_edge" and src:
            src = f"{WGE_SOURCE}; helpers (gDer, dilation33, set_border) from " + src.split(" + ", 1)[-1]
        methods[meth] = METHOD_CALLS[meth] | {"source": src or "not run"}
    out = {
        "format": 1,
        "description": "Estimates of the authors' MATLAB code (GNU Octave) on images rebuilt by tests/reference/images.py; "
                       "see tests/reference/README.md",
        "white_level": 1.0,
        "octave": octave_versions(work),
        "harness": "shared/tools/cc_reference/run_reference.sh (driver.m); img255 = 255*img, img01 = img",
        "tool": "tests/reference/make_reference_estimates.py",
        "reference_preprocessed": "noisy images only: the same references run on abs(img) and on max(img, 0)",
        "methods": methods,
        "images": images,
    }
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    n_err = sum("error" in r for im in images for r in im["reference"].values())
    log(f"wrote {args.out}: {len(images)} images, {sum(len(im['reference']) for im in images)} results, {n_err} reference errors")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
