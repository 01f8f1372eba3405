"""Scale-out on Dask: a real ``distributed.LocalCluster`` (2 worker processes) generates, renders
(VTK), benchmarks and verifies small datasets to the same bytes as one process; a worker killed
mid-task has its task retried and the run still ends byte-identical; scheduler errors.

The rendered datasets are the hand-written analytic plane stages of ``test_render_pipeline``
(four illuminant variants, two noisy), at 96x64 pixels.
"""

from __future__ import annotations

import hashlib
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from ccnord_usd.errors import InputError
from render_backends.base import RenderOptions
from render_backends.vtk_backend.backend import VTKBackend
from tests.test_render_pipeline import make_dataset

pytest.importorskip("distributed")

OPTIONS = RenderOptions(supersampling=2, resolution=(96, 64))
METHODS = "gray_world,lch_ridge"
STALLING = "tests.test_distributed:StallingVTK"


class StallingVTK(VTKBackend):
    """The VTK backend, except that it stalls in one render while its dataset is armed.

    Armed: a folder ``<dataset>.stall`` exists beside the dataset folder.  The render of variant
    ``cluster_01`` of ``scene_00001`` then writes this process's PID to ``<dataset>.stall/pid``
    and sleeps, so a test can kill the worker process mid-task, after the scene's first images
    were written.  Once ``pid`` exists, renders are plain VTK (the retried task runs through).
    """

    def render(self, stage_path, variant, options):
        stage = Path(stage_path)
        stall = stage.parents[1].with_name(stage.parents[1].name + ".stall")
        if stage.stem == "scene_00001" and variant == "cluster_01" and stall.is_dir() and not (stall / "pid").exists():
            (stall / "pid.tmp").write_text(str(os.getpid()))
            os.replace(stall / "pid.tmp", stall / "pid")
            time.sleep(120)
        return super().render(stage_path, variant, options)


def tree(root: Path) -> dict[str, str]:
    """SHA-256 of every file under ``root`` by relative path."""
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def cluster():
    """A real Dask LocalCluster of 2 worker processes (one thread each) and its executor."""
    from ccnord_usd.render.executor import close_worker_backends, make_executor

    ex = make_executor(2, "local")
    assert ex.workers == 2 and len(set(ex.worker_pids().values())) == 2
    yield ex
    ex.close()
    close_worker_backends()


@pytest.fixture(scope="module")
def rendered_once(tmp_path_factory):
    """Two plane scenes rendered in this process (relight: the canonical stored, the rest derived)."""
    from ccnord_usd.render.pipeline import render_dataset

    root = make_dataset(tmp_path_factory.mktemp("one") / "ds", 2)
    render_dataset(root, backend="vtk", options=OPTIONS, workers=1, quiet=True)
    return root


def test_render_on_dask_gives_the_bytes_of_one_process(cluster, rendered_once, tmp_path):
    from ccnord_usd.render.pipeline import render_dataset

    root = make_dataset(tmp_path / "ds", 2)
    summary = render_dataset(root, backend="vtk", options=OPTIONS, quiet=True, executor=cluster)
    assert summary.scenes == 2 and summary.images_written > 0
    ours, ref = tree(root / "renders"), tree(rendered_once / "renders")
    assert any(k.endswith("canonical.exr") for k in ours) and "vtk/ground_truth.csv" in ours
    assert ours == ref


def test_benchmark_on_dask_gives_the_numbers_of_one_process(cluster, rendered_once):
    from ccnord_usd.constancy.benchmark import per_image_csv, run_benchmark

    one = run_benchmark(rendered_once, methods=METHODS, write=False, workers=1)
    dask = run_benchmark(rendered_once, methods=METHODS, write=False, executor=cluster)
    assert len(dask.images) == len(one.images) > 0

    def strip_times(text: str) -> list[str]:  # the last column is each estimate's run time
        return [line.rsplit(",", 1)[0] for line in text.splitlines()]

    assert strip_times(per_image_csv(dask)) == strip_times(per_image_csv(one))
    drop = lambda rows: [{k: v for k, v in r.items() if k != "runtime_s"} for r in rows]  # noqa: E731
    assert drop(dask.rows()) == drop(one.rows())


def test_generate_and_verify_on_dask_give_the_bytes_of_one_process(cluster, tmp_path):
    from ccnord_usd.dataset import catalogue_for, chunk_bounds, generate_dataset
    from ccnord_usd.spec import spec_from_recipe
    from ccnord_usd.verify import verify_dataset

    assert chunk_bounds(5, 2, per_worker=1) == [(0, 3), (3, 5)]
    spec = spec_from_recipe(21, 2, resolution=(64, 44))
    catalogue = catalogue_for(spec)
    generate_dataset(tmp_path / "one", spec, quiet=True, catalogue=catalogue)
    generate_dataset(tmp_path / "dask", spec, quiet=True, catalogue=catalogue, executor=cluster)
    one, dask = tree(tmp_path / "one"), tree(tmp_path / "dask")
    assert "manifest.json" in one and sum(k.startswith("stages/") for k in one) == 2
    assert dask == one
    # verify on the cluster through its address (tcp://...): regenerates inside the dataset folder
    report = verify_dataset(tmp_path / "dask", scheduler=cluster.client.scheduler.address)
    assert report.ok, report.to_json()
    assert not list((tmp_path / "dask").glob(".tmp-*"))


def test_bad_scheduler_is_a_one_line_error_exit_2(tmp_path, capsys):
    import dask

    from ccnord_usd.cli import main
    from ccnord_usd.render.executor import make_executor

    root = make_dataset(tmp_path / "ds", 1)
    with pytest.raises(SystemExit) as exc:
        main(["render", str(root), "--scheduler", "nonsense"])
    assert exc.value.code == 2
    assert "is not 'local' or a Dask scheduler address" in capsys.readouterr().err
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        assert main(["render", str(root), "--scheduler", "tcp://127.0.0.1:1", "--resolution", "8x8"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ccnord render: error: Dask scheduler tcp://127.0.0.1:1: cannot connect"), err
    assert not (root / "renders").exists()
    with pytest.raises(InputError, match="cannot connect"):
        make_executor(2, "tcp://127.0.0.1:1", connect_timeout=1)


def test_worker_killed_mid_task_is_retried_and_the_run_ends_byte_identical(cluster, tmp_path):
    """Kill the worker process rendering scene 1 (after 2 of its 4 images); Dask reruns the task."""
    from ccnord_usd.render.pipeline import render_dataset

    ref = make_dataset(tmp_path / "ref", 3)
    render_dataset(ref, backend=STALLING, strategy="render", options=OPTIONS, workers=1, quiet=True)

    victim = make_dataset(tmp_path / "victim", 3)
    stall = tmp_path / "victim.stall"
    stall.mkdir()
    pids_before = set(cluster.worker_pids().values())
    seen: dict[str, object] = {}

    def kill_when_stalled() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (stall / "pid").exists():
            time.sleep(0.02)
        pid = int((stall / "pid").read_text())
        seen["pid"] = pid
        seen["written"] = sorted(p.name for p in (victim / "renders" / "vtk" / "scene_00001").glob("*.exr"))
        os.kill(pid, signal.SIGKILL)

    killer = threading.Thread(target=kill_when_stalled, daemon=True)
    killer.start()
    summary = render_dataset(victim, backend=STALLING, strategy="render", options=OPTIONS, quiet=True, executor=cluster)
    killer.join(timeout=10)
    assert seen.get("pid") in pids_before, "the stalled render did not run in a Dask worker"
    assert seen["written"] == ["canonical.exr", "cluster_00.exr"], "not killed mid-task"
    assert summary.images_skipped == 2 and summary.images_written == 3 * 4 - 2  # the retry resumed scene 1
    assert tree(victim / "renders") == tree(ref / "renders")
    assert not list((victim / "renders").rglob(".tmp-*"))
    # the nanny restarted the killed worker: the cluster has two workers again
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(cluster.client.nthreads()) < 2:
        time.sleep(0.2)
    pids_after = set(cluster.worker_pids().values())
    assert len(pids_after) == 2 and seen["pid"] not in pids_after
