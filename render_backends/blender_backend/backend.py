"""The parent side of the Blender backend: one long-lived Blender subprocess, many jobs.

:class:`BlenderBackend` reads what it needs from the stage with usd-core
(:mod:`.stage_facts`), writes a small override layer selecting the variant, and
sends the job to :mod:`.worker` running inside Blender's Python.  The worker
imports the layer with Blender's USD importer, fixes what the importer leaves out
and renders with Cycles on the CPU to a float32 OpenEXR in a private temporary
folder, which is read back here and deleted.

Protocol: one JSON object per line; requests on the worker's stdin, replies on a
dedicated inherited pipe (Blender's stdout and stderr go to a log file, whose tail
is quoted in error messages).

Which Blender: ``$CCNORD_BLENDER`` when set -- a ``blender`` executable (run as
``blender -b --factory-startup --python worker.py -- ...``) or a Python that can
``import bpy`` -- otherwise ``.venv-blender/bin/python`` of the repository root.
The subprocess's HOME, XDG_CONFIG_HOME, XDG_CACHE_HOME, XDG_DATA_HOME and TMPDIR
point into the private folder, so Blender writes nothing into the user's home.
"""

from __future__ import annotations

import itertools
import json
import os
import select
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import weakref
from pathlib import Path

import numpy as np

from render_backends.base import BackendError, RenderOptions
from render_backends.blender_backend.stage_facts import StageFacts, read_stage_facts, write_override_layer

#: Environment variable naming the Blender executable or bpy-capable Python.
ENV_VAR = "CCNORD_BLENDER"
#: The repository root (the package lives in render_backends/blender_backend/).
REPO_ROOT = Path(__file__).resolve().parents[2]
#: The default: the Blender virtual environment that the project's set-up creates.
DEFAULT_PYTHON = REPO_ROOT / ".venv-blender" / "bin" / "python"
WORKER_SCRIPT = Path(__file__).resolve().parent / "worker.py"
#: Defaults of the settings a caller may change through ``RenderOptions.extra``.
EXTRA_DEFAULTS = {"seed": "0", "pixel_filter": "BOX", "filter_width": "1.0"}
_PIXEL_FILTERS = {"BOX", "GAUSSIAN", "BLACKMAN_HARRIS"}
_LOG_TAIL_CHARS = 300


_WORKDIR_PREFIX = "ccnord-blender-"


def _remove_stale_workdirs() -> None:
    """Delete private folders left by backends whose process was killed (``ccnord-blender-<pid>-*``).

    A folder is stale when the process whose id it names no longer exists; folders of
    living processes, and folders named otherwise, are left alone.
    """
    root = Path(tempfile.gettempdir())
    for folder in root.glob(f"{_WORKDIR_PREFIX}*-*"):
        pid_text = folder.name[len(_WORKDIR_PREFIX) :].split("-", 1)[0]
        if not pid_text.isdigit() or int(pid_text) == os.getpid() or not folder.is_dir():
            continue
        try:
            os.kill(int(pid_text), 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
        except PermissionError:
            pass  # alive, someone else's


class _WorkerCrashed(Exception):
    """The worker exited or broke the protocol (a restart may help)."""


class _WorkerTimeout(Exception):
    """The worker did not answer in time (it has been killed)."""


def blender_command() -> tuple[list[str], Path]:
    """The command line prefix that runs the worker, and the executable it names.

    Raises
    ------
    BackendError
        When the executable does not exist or is not executable.
    """
    configured = os.environ.get(ENV_VAR, "").strip()
    exe = Path(configured).expanduser() if configured else DEFAULT_PYTHON
    if not exe.is_file():
        hint = f"${ENV_VAR}={configured}" if configured else f"the Blender venv ({DEFAULT_PYTHON})"
        raise BackendError(f"Blender not found: {hint} does not exist (run the project's set-up, or set {ENV_VAR})")
    if not os.access(exe, os.X_OK):
        raise BackendError(f"Blender not usable: {exe} is not executable")
    if exe.name.lower().startswith("blender"):
        return [str(exe), "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(WORKER_SCRIPT), "--"], exe
    return [str(exe), "-B", str(WORKER_SCRIPT)], exe


def _terminate(proc: subprocess.Popen, reply_fd: int, grace_s: float = 5.0) -> None:
    """End a worker: close its stdin (it exits its request loop), then kill its process group."""
    try:
        if proc.stdin is not None and not proc.stdin.closed:
            proc.stdin.close()
    except OSError:
        pass
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the worker's own session, started by us
        except (ProcessLookupError, PermissionError):
            pass
        try:
            proc.wait(timeout=10.0)  # SIGKILL is not ignorable: this only reaps it
        except subprocess.TimeoutExpired:
            pass
    try:
        os.close(reply_fd)
    except OSError:
        pass


class _Worker:
    """One running worker process and its reply pipe."""

    def __init__(self, command: list[str], workdir: Path, startup_timeout_s: float):
        self.log_path = workdir / "blender.log"
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV")}
        home = workdir / "home"
        for sub in ("", "config", "cache", "data", "tmp"):
            (home / sub).mkdir(parents=True, exist_ok=True)
        env.update(
            HOME=str(home),
            XDG_CONFIG_HOME=str(home / "config"),
            XDG_CACHE_HOME=str(home / "cache"),
            XDG_DATA_HOME=str(home / "data"),
            TMPDIR=str(home / "tmp"),
            PYTHONNOUSERSITE="1",
            PYTHONDONTWRITEBYTECODE="1",
        )
        read_fd, write_fd = os.pipe()
        os.set_inheritable(write_fd, True)
        log = open(self.log_path, "ab")
        try:
            self.proc = subprocess.Popen(
                [*command, "--reply-fd", str(write_fd)],
                stdin=subprocess.PIPE,
                stdout=log,
                stderr=subprocess.STDOUT,
                pass_fds=(write_fd,),
                env=env,
                cwd=str(workdir),
                start_new_session=True,
            )
        except OSError as exc:
            os.close(read_fd)
            raise BackendError(f"cannot start Blender ({command[0]}): {exc}") from None
        finally:
            os.close(write_fd)
            log.close()
        self.reply_fd = read_fd
        self._buffer = b""
        self._finalizer = weakref.finalize(self, _terminate, self.proc, read_fd)
        hello = self.receive(startup_timeout_s)
        if not hello.get("ready"):
            self.close()
            raise _WorkerCrashed(hello.get("error", "worker did not start"))
        self.versions: dict[str, str] = dict(hello.get("versions", {}))

    def alive(self) -> bool:
        return self.proc.poll() is None

    def log_tail(self) -> str:
        """The last line(s) of Blender's output, on one line."""
        try:
            text = self.log_path.read_bytes()[-4096:].decode("utf-8", "replace")
        except OSError:
            return ""
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return " | ".join(lines[-3:])[-_LOG_TAIL_CHARS:]

    def truncate_log(self) -> None:
        try:
            os.truncate(self.log_path, 0)  # the worker writes in append mode
        except OSError:
            pass

    def send(self, message: dict) -> None:
        try:
            self.proc.stdin.write((json.dumps(message) + "\n").encode("utf-8"))
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError) as exc:
            raise _WorkerCrashed(f"worker gone ({exc})") from None

    def receive(self, timeout_s: float) -> dict:
        """The next reply line, or _WorkerTimeout / _WorkerCrashed."""
        deadline = time.monotonic() + timeout_s
        while b"\n" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                self.close(grace_s=0.0)
                raise _WorkerTimeout(f"no answer within {timeout_s:g} s")
            ready, _, _ = select.select([self.reply_fd], [], [], left)
            if not ready:
                continue
            chunk = os.read(self.reply_fd, 65536)
            if not chunk:  # every writer closed: the worker exited
                try:
                    code = self.proc.wait(timeout=5.0)
                except subprocess.TimeoutExpired:
                    code = None
                self.close(grace_s=0.0)
                raise _WorkerCrashed(f"Blender exited (code {code})")
            self._buffer += chunk
        line, self._buffer = self._buffer.split(b"\n", 1)
        try:
            return json.loads(line)
        except json.JSONDecodeError:
            self.close(grace_s=0.0)
            raise _WorkerCrashed("garbled reply from the worker") from None

    def close(self, grace_s: float = 5.0) -> None:
        if self._finalizer.alive:
            self._finalizer.detach()
            _terminate(self.proc, self.reply_fd, grace_s)


class BlenderBackend:
    """Render USD stages with Blender/Cycles (CPU, deterministic) in a long-lived subprocess.

    Parameters
    ----------
    command
        The command prefix running the worker (default: from ``$CCNORD_BLENDER`` or the
        Blender venv, see :func:`blender_command`); resolved at the first render.

    Notes
    -----
    ``RenderOptions`` used: ``samples`` (Cycles samples per pixel, fixed: no adaptive
    sampling), ``bounces`` (``max_bounces`` and the diffuse/glossy/transmission limits;
    0 is direct light only), ``threads``, ``resolution``, ``timeout_s`` (start-up and
    each render).  ``extra``: ``seed`` (Cycles seed, default 0), ``pixel_filter``
    (``BOX`` default, ``GAUSSIAN``, ``BLACKMAN_HARRIS``) and ``filter_width`` (pixels,
    default 1: a box over the pixel, like the VTK backend's supersampling).
    ``supersampling`` is ignored (Cycles integrates over the pixel itself).
    """

    name = "blender"

    def __init__(self, command: list[str] | None = None):
        self._command = list(command) if command else None
        self._lock = threading.Lock()
        self._worker: _Worker | None = None
        _remove_stale_workdirs()
        self._workdir = Path(tempfile.mkdtemp(prefix=f"{_WORKDIR_PREFIX}{os.getpid()}-"))
        self._jobs = itertools.count()
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self._workdir), True)
        self._versions: dict[str, str] | None = None
        self.last_seconds: dict[str, float] = {}

    # -- process management -------------------------------------------------------------

    def _ensure_worker(self, timeout_s: float) -> _Worker:
        if self._worker is not None and self._worker.alive():
            return self._worker
        if self._worker is not None:
            self._worker.close(grace_s=0.0)
            self._worker = None
        command = self._command or blender_command()[0]
        self._worker = _Worker(command, self._workdir, timeout_s)
        self._versions = self._worker.versions
        return self._worker

    def _kill_worker(self) -> None:
        if self._worker is not None:
            self._worker.close(grace_s=0.0)
            self._worker = None

    def close(self) -> None:
        """End the subprocess and delete the private folder (idempotent)."""
        with self._lock:
            if self._worker is not None:
                self._worker.close()  # closing its stdin ends the worker's request loop
                self._worker = None
            self._finalizer()

    def __enter__(self) -> BlenderBackend:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- Backend protocol ----------------------------------------------------------------

    def versions(self) -> dict[str, str]:
        """Blender, its USD and OCIO versions, the build hash and the worker's version.

        Starts the subprocess if it is not running.
        """
        with self._lock:
            if self._versions is None:
                try:
                    self._ensure_worker(120.0)
                except (_WorkerCrashed, _WorkerTimeout) as exc:
                    raise BackendError(f"Blender did not start: {exc}") from None
            return {**self._versions, "cycles_device": "CPU"}

    def render(self, stage_path: Path, variant: str | None, options: RenderOptions) -> np.ndarray:
        """Render ``stage_path`` with ``variant`` selected; float32 (H, W, 3) linear Rec.709.

        Raises
        ------
        StageInputError
            (an InputError and a BackendError) when the stage cannot be read or lacks
            the variant.
        BackendError
            One line naming stage and variant when Blender is missing, fails, crashes
            (after one retry with a fresh subprocess) or exceeds ``options.timeout_s``.
        """
        stage_path = Path(stage_path)
        what, facts, (width, height), extra, pixel_filter = _job_settings(stage_path, variant, options, "render")
        with self._lock:
            if not self._finalizer.alive:
                raise BackendError(f"blender: cannot render {what}: backend is closed")
            job_id = next(self._jobs)
            layer = self._workdir / f"job{job_id:06d}.usda"
            output = self._workdir / f"job{job_id:06d}.exr"
            write_override_layer(layer, stage_path, facts, variant)
            job = _job_message(facts, layer, output, (width, height), options, extra, pixel_filter)
            try:
                return self._render_locked(job, output, (width, height), options.timeout_s, what)
            finally:
                for p in (layer, output):
                    p.unlink(missing_ok=True)

    def export_blend(self, stage_path: Path, variant: str | None, options: RenderOptions, blend_path: Path) -> dict:
        """Save the scene as this backend renders it (``ccnord export-blend``) to ``blend_path``.

        The .blend holds the imported stage with every fix :func:`.worker.prepare_scene` makes
        (light radius and intensity convention, Lambertian materials, texture colour spaces,
        black world, camera, resolution, Cycles settings of ``options``), the textures packed,
        and the stage facts as scene custom properties ``ccnord_*``.  Rendering it in Blender
        (F12, or ``bpy.ops.render.render``) gives this backend's image.  Written atomically.

        Raises
        ------
        StageInputError
            Bad stage or variant (one line naming the file).
        BackendError
            No Blender, or Blender failed.
        """
        from ccnord_usd.atomic import atomic_path

        stage_path = Path(stage_path)
        what, facts, (width, height), extra, pixel_filter = _job_settings(stage_path, variant, options, "export")
        blend_path = Path(blend_path)
        with self._lock, atomic_path(blend_path) as tmp:
            if not self._finalizer.alive:
                raise BackendError(f"blender: cannot export {what}: backend is closed")
            job_id = next(self._jobs)
            layer = self._workdir / f"job{job_id:06d}.usda"
            write_override_layer(layer, stage_path, facts, variant)
            job = _job_message(facts, layer, self._workdir / f"job{job_id:06d}.exr", (width, height), options, extra, pixel_filter)
            job.update(op="save_blend", blend=str(tmp.resolve()), blend_name=blend_path.name,
                       properties={"stage": str(stage_path.resolve()), "variant": variant or "",
                                   "meters_per_unit": facts.meters_per_unit, "samples": int(options.samples),
                                   "bounces": int(options.bounces)})
            try:
                worker = self._ensure_worker(options.timeout_s)
                worker.truncate_log()
                worker.send(job)
                reply = worker.receive(options.timeout_s)
            except (_WorkerTimeout, _WorkerCrashed) as exc:
                self._kill_worker()
                raise BackendError(f"blender: cannot export {what}: {exc}") from None
            except BackendError as exc:
                raise BackendError(f"blender: {what}: {exc}") from None
            finally:
                layer.unlink(missing_ok=True)
            if not reply.get("ok"):
                raise BackendError(f"blender: cannot export {what}: {reply.get('error', 'unknown error')}")
            if not tmp.is_file() or tmp.stat().st_size == 0:
                raise BackendError(f"blender: cannot export {what}: Blender wrote no file")
        return {"blend": str(blend_path), "resolution": [width, height], "seconds": reply.get("seconds", {})}

    def _render_locked(self, job: dict, output: Path, resolution: tuple[int, int], timeout_s: float, what: str) -> np.ndarray:
        from ccnord_usd.exr import read_exr

        last_problem = ""
        for attempt in (1, 2):
            output.unlink(missing_ok=True)
            worker = None
            try:
                worker = self._ensure_worker(timeout_s)
                worker.truncate_log()
                worker.send(job)
                reply = worker.receive(timeout_s)
            except _WorkerTimeout as exc:
                tail = worker.log_tail() if worker is not None else ""
                self._kill_worker()
                # A render that ran out of time would run out again: no retry.
                raise BackendError(f"blender: {what}: timed out ({exc}){'; last output: ' + tail if tail else ''}") from None
            except BackendError as exc:  # no Blender to run
                raise BackendError(f"blender: {what}: {exc}") from None
            except _WorkerCrashed as exc:
                tail = worker.log_tail() if worker is not None else self._log_tail()
                self._kill_worker()
                last_problem = f"{exc}{'; last output: ' + tail if tail else ''}"
                continue  # restart once
            if not reply.get("ok"):
                # The worker survived and reported why (same input, same answer: no retry).
                raise BackendError(f"blender: {what}: {reply.get('error', 'unknown error')}")
            self.last_seconds = {k: float(v) for k, v in reply.get("seconds", {}).items()}
            try:
                rgb, _ = read_exr(output)
            except Exception as exc:  # a truncated or missing file
                last_problem = f"unreadable output image ({str(exc).splitlines()[0]})"
                self._kill_worker()
                continue
            width, height = resolution
            if rgb.shape != (height, width, 3):
                raise BackendError(f"blender: {what}: image of shape {rgb.shape}, expected {(height, width, 3)}")
            return np.ascontiguousarray(rgb, dtype=np.float32)
        raise BackendError(f"blender: {what}: failed twice: {last_problem}")

    def _log_tail(self) -> str:
        path = self._workdir / "blender.log"
        try:
            text = path.read_bytes()[-4096:].decode("utf-8", "replace")
        except OSError:
            return ""
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return " | ".join(lines[-3:])[-_LOG_TAIL_CHARS:]


def _job_settings(stage_path: Path, variant: str | None, options: RenderOptions, verb: str,
                  what_suffix: str = "") -> tuple[str, StageFacts, tuple[int, int], dict, str]:
    """The checked settings every Blender job starts from (render, passes, export).

    Returns ``(what, facts, (width, height), extra, pixel_filter)``: ``what`` names the stage and
    variant for messages, ``extra`` is :data:`EXTRA_DEFAULTS` updated by the options' known keys.

    Raises
    ------
    StageInputError
        When the stage cannot be read or lacks the variant.
    BackendError
        ``blender: cannot <verb> <what>: ...`` for a missing or non-positive resolution or an
        unknown pixel filter.
    """
    what = f"{stage_path} (variant {variant if variant is not None else 'as authored'}){what_suffix}"
    facts = read_stage_facts(stage_path, variant)
    resolution = options.resolution or facts.resolution
    if resolution is None:
        raise BackendError(f"blender: cannot {verb} {what}: no resolution in the stage's render settings or options")
    width, height = (int(v) for v in resolution)
    if width <= 0 or height <= 0:
        raise BackendError(f"blender: cannot {verb} {what}: resolution {width}x{height}")
    extra = {**EXTRA_DEFAULTS, **{k: v for k, v in options.extra.items() if k in EXTRA_DEFAULTS}}
    pixel_filter = str(extra["pixel_filter"]).upper()
    if pixel_filter not in _PIXEL_FILTERS:
        raise BackendError(f"blender: cannot {verb} {what}: pixel_filter {pixel_filter!r} not one of {sorted(_PIXEL_FILTERS)}")
    return what, facts, (width, height), extra, pixel_filter


def _job_message(
    facts: StageFacts,
    layer: Path,
    output: Path,
    resolution: tuple[int, int],
    options: RenderOptions,
    extra: dict[str, str],
    pixel_filter: str,
) -> dict:
    """The worker's render request for one job."""
    if options.samples < 1 or options.bounces < 0 or options.threads < 1:
        raise BackendError(f"blender: samples {options.samples}, bounces {options.bounces}, threads {options.threads} out of range")
    cam = facts.camera
    return {
        "op": "render",
        "usd": str(layer),
        "output": str(output),
        "resolution": [int(resolution[0]), int(resolution[1])],
        "camera": {
            "name": cam.name,
            "focal_length": cam.focal_length,
            "horizontal_aperture": cam.horizontal_aperture,
            "vertical_aperture": cam.vertical_aperture,
            "clipping_range": list(cam.clipping_range),
        },
        "lights": [
            {"name": l.name, "kind": l.kind, "treat_as_point": l.treat_as_point, "normalize": l.normalize, "radius": l.radius}
            for l in facts.lights
        ],
        "textures": dict(sorted(facts.textures.items())),
        "samples": int(options.samples),
        "bounces": int(options.bounces),
        "threads": int(options.threads),
        "seed": int(extra["seed"]),
        "pixel_filter": pixel_filter,
        "filter_width": float(extra["filter_width"]),
    }
