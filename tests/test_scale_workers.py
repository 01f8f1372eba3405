"""Issue 9, the serial parts of a run: scenes planned in the workers, Dask workers that allocate
and idle like the process pool's, and a resume key that is the one it always was.

Real parts: the hand-written plane stages of ``test_render_pipeline``, a real process pool, a
real ``distributed.LocalCluster`` and real glibc ``mallopt`` in a fresh interpreter.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.render.jobs import parse_variant_selection
from tests.test_render_pipeline import make_dataset

REPO = Path(__file__).resolve().parents[1]
OPTS = {"resolution": [48, 32], "supersampling": 1}


def _plan_args(root: Path):
    from ccnord_usd.render.pipeline import discover_stages

    stages = discover_stages(root)
    return stages, root / "renders" / "vtk", parse_variant_selection("all"), "relight", "vtk", OPTS


@pytest.fixture(scope="module")
def pool():
    from ccnord_usd.render.executor import ProcessExecutor

    ex = ProcessExecutor(2)
    yield ex
    ex.close()


def test_workers_plan_the_jobs_this_process_plans(pool, tmp_path):
    from ccnord_usd.render.pipeline import plan_scenes

    root = make_dataset(tmp_path / "ds", 5)
    stages, folder, selection, strategy, backend, opts = _plan_args(root)
    here = plan_scenes(stages, folder, selection, strategy, backend, opts)
    there = plan_scenes(stages, folder, selection, strategy, backend, opts, executor=pool)
    assert [j.scene for j in there] == [f"scene_{k:05d}" for k in range(5)]
    assert there == here  # frozen dataclasses: every field, colours and noise seeds included
    assert len(set(pool.worker_pids().values())) == 2  # both workers exist (the chunks went to the pool)
    assert {len(j.variants) for j in there} == {4} and all(j.stage_sha256 for j in there)


def test_a_refused_stage_is_the_first_in_scene_order_whatever_the_workers(pool, tmp_path):
    from ccnord_usd.render.pipeline import plan_scenes

    root = make_dataset(tmp_path / "ds", 6)
    for k in (3, 5):  # two bad stages in different chunks: the message names scene 3 for any worker count
        (root / "stages" / f"scene_{k:05d}.usda").write_text("#usda 1.0\n(\n    defaultPrim = \"World\"\n)\ndef Xform \"World\" {}\n")
    args = _plan_args(root)
    with pytest.raises(InputError) as serial:
        plan_scenes(*args)
    with pytest.raises(InputError) as parallel:
        plan_scenes(*args, executor=pool)
    assert "scene_00003.usda" in str(serial.value)
    assert str(parallel.value) == str(serial.value)


def test_render_with_a_pool_plans_in_the_pool_and_writes_the_bytes_of_one_process(pool, tmp_path):
    from ccnord_usd.render.pipeline import render_dataset
    from render_backends.base import RenderOptions

    def tree(r: Path) -> dict[str, str]:
        return {p.relative_to(r).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(r.rglob("*")) if p.is_file()}

    options = RenderOptions(resolution=(48, 32), supersampling=1)
    one = make_dataset(tmp_path / "one", 3)
    two = make_dataset(tmp_path / "two", 3)
    render_dataset(one, options=options, workers=1, quiet=True)
    render_dataset(two, options=options, executor=pool, quiet=True)
    a, b = tree(one / "renders"), tree(two / "renders")
    assert a == b and any(k.endswith("canonical.exr") for k in a)


def test_resume_key_is_the_sha256_of_the_full_payload(tmp_path):
    """The key's bytes are fixed by records on disk: recompute it here the long way (asdict)."""
    from ccnord_usd.render.jobs import SceneJob, VariantSpec
    from ccnord_usd.render.pipeline import RECORD_FORMAT, resume_key

    base = VariantSpec("canonical", (0.5, 0.25, 1.0))
    noisy = VariantSpec("cluster_01", (0.1, 0.2, 0.30000001192092896), 1e-4, 12345, ((0.1, 0.2, 0.3), (1.0, 1.0, 1.0)))
    job = SceneJob("scene_00000", "/x/s.usda", "/x/out", (base, noisy), base, "relight", "vtk", {"b": 1, "a": [2, 3]}, "ab" * 32)
    versions = {"vtk": "9.7.2", "backend": "1"}

    def long_way(spec: VariantSpec) -> str:
        def d(s: VariantSpec) -> dict:
            out = dataclasses.asdict(s)
            if not out["lights_rgb"]:
                del out["lights_rgb"]
            return out

        payload = {"format": RECORD_FORMAT, "backend": "vtk", "versions": dict(sorted(versions.items())),
                   "options": job.options, "strategy": "relight", "stage_sha256": "ab" * 32,
                   "variant": d(spec), "base": d(base)}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()

    assert resume_key(job, base, versions) == long_way(base)
    assert resume_key(job, noisy, versions) == long_way(noisy)
    assert resume_key(job, noisy, versions) != resume_key(job, dataclasses.replace(noisy, noise_seed=12346), versions)


def test_malloc_thresholds_are_restored_only_where_dask_fixed_them():
    code = "from ccnord_usd.render.dask_executor import restore_large_block_reuse as r; print(r())"
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"}
    plain = subprocess.run([sys.executable, "-c", code], env=env, cwd=REPO, capture_output=True, text=True, check=True)
    fixed = subprocess.run([sys.executable, "-c", code], env={**env, "MALLOC_TRIM_THRESHOLD_": "65536"}, cwd=REPO,
                           capture_output=True, text=True, check=True)
    assert plain.stdout.strip() == "False"
    assert fixed.stdout.strip() == ("True" if sys.platform.startswith("linux") else "False")


def _worker_facts() -> tuple:
    import dask

    return (os.environ.get("MALLOC_TRIM_THRESHOLD_"), dask.config.get("distributed.worker.profile.enabled"),
            str(dask.config.get("distributed.worker.memory.monitor-interval")))


def test_local_dask_workers_allocate_like_pool_workers_and_do_not_profile():
    pytest.importorskip("distributed")
    from ccnord_usd.render.executor import make_executor

    had = os.environ.get("MALLOC_TRIM_THRESHOLD_")
    ex = make_executor(2, "local")
    try:
        facts = set(ex.client.run(_worker_facts).values())
        leaked = os.environ.get("MALLOC_TRIM_THRESHOLD_")  # Dask's nanny writes its pre-spawn variables here
    finally:
        ex.close()
    assert facts == {(None, False, "1s")}
    assert leaked == had  # a process pool started after the cluster allocates as before
