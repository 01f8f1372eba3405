"""The CLI's dispatcher (ccnord_usd/cli/__init__.py) and its one error path (ccnord_usd/cli_errors.py).

Commands are run in-process through :func:`ccnord_usd.cli.main` or :func:`run_command` with real
exceptions raised by real operations (a write under a regular file, a USD error from opening a bad
layer), and the exit code and the one stderr line are checked.
"""

from __future__ import annotations

import errno
import json

import pytest

from ccnord_usd.cli import main
from ccnord_usd.cli_errors import (
    EXIT_BAD_INPUT,
    EXIT_CHECK_FAILED,
    EXIT_INTERRUPTED,
    EXIT_TERMINATED,
    Terminated,
    describe_os_error,
    one_line,
    run_command,
)
from ccnord_usd.errors import CheckFailed, InputError
from ccnord_usd.version import __version__


def _err(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    out = capsys.readouterr().out
    assert out.startswith("usage: ccnord") and "generate" in out and "inspect" in out


def test_version_and_usage_errors(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.strip() == f"ccnord-usd {__version__}"
    with pytest.raises(SystemExit) as info:
        main(["no-such-command"])
    assert info.value.code == 2
    err = _err(capsys)
    assert err[-1].startswith("ccnord: error: argument COMMAND: invalid choice: 'no-such-command'")


def _raise(exc: BaseException):
    def func(args):
        raise exc
    return func


@pytest.mark.parametrize("exc, code, line", [
    (InputError("x.usda: bad\tthing\nhere"), EXIT_BAD_INPUT, "ccnord t: error: x.usda: bad thing here"),
    (CheckFailed("2 differing"), EXIT_CHECK_FAILED, "ccnord t: 2 differing"),
    (KeyboardInterrupt(), EXIT_INTERRUPTED, "ccnord t: interrupted"),
    (Terminated(), EXIT_TERMINATED, "ccnord t: terminated (SIGTERM)"),
    (SystemExit(3), EXIT_BAD_INPUT, "ccnord t: error: a plug-in or library called sys.exit(3) during the command; stopped"),
    (UnicodeEncodeError("utf-8", "\udcff", 0, 1, "surrogates not allowed"), EXIT_BAD_INPUT,
     "ccnord t: error: a file name or text is not valid UTF-8 ('utf-8' codec can't encode character '\\udcff' in position 0: "
     "surrogates not allowed)"),
])
def test_each_kind_of_failure_is_one_line_and_its_exit_code(capsys, exc, code, line):
    assert run_command("t", _raise(exc), None, []) == code
    assert _err(capsys) == [line]


def test_real_os_errors_name_the_path_and_the_problem(tmp_path, capsys):
    (tmp_path / "file").write_text("x")

    def under_a_file(args):
        (tmp_path / "file" / "out.txt").write_text("y")

    assert run_command("t", under_a_file, None, []) == EXIT_BAD_INPUT
    assert _err(capsys) == [f"ccnord t: error: {tmp_path / 'file' / 'out.txt'}: a part of the path is a file, not a folder"]

    def rename_missing(args):
        import os

        os.rename(tmp_path / "none", tmp_path / "dest")

    assert run_command("t", rename_missing, None, []) == EXIT_BAD_INPUT
    assert _err(capsys) == [f"ccnord t: error: {tmp_path / 'none'} -> {tmp_path / 'dest'}: No such file or directory"]


def test_os_error_descriptions():
    assert describe_os_error(OSError(errno.ENOSPC, "No space", "/d/x.exr")).startswith("/d/x.exr: no space left on the device")
    assert describe_os_error(OSError(errno.EROFS, "Read-only", "/ro")) == "/ro: read-only file system"
    assert describe_os_error(OSError(errno.EACCES, "Permission denied", b"/bad\xff")) == "/bad\\xff: Permission denied"
    assert describe_os_error(OSError(errno.EIO, None)) == "EIO"  # no message: the errno's name
    assert describe_os_error(OSError("odd\nmessage")) == "odd message"


def test_a_usd_error_is_one_line_without_the_source_locations(tmp_path, capsys):
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef Xform \"A\" {\n  nonsense here\n")

    def open_bad(args):
        from pxr import Usd

        Usd.Stage.Open(str(bad))

    assert run_command("t", open_bad, None, []) == EXIT_BAD_INPUT
    (line,) = _err(capsys)
    assert line.startswith("ccnord t: error: USD: ") and "bad.usda" in line and "Error in '" not in line


def test_a_bug_keeps_its_traceback():
    with pytest.raises(ZeroDivisionError):
        run_command("t", lambda args: 1 / 0, None, [])


def test_one_line_of_an_unprintable_object():
    class Unprintable:
        def __str__(self):
            raise UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte")

    assert one_line(Unprintable()) == "Unprintable (message not decodable)"
    assert one_line("a\t\tb\n\nc  ") == "a b c"


def test_cameras_lists_and_checks_cameras(tmp_path, capsys):
    assert main(["cameras", "--json"]) == 0
    records = json.loads(capsys.readouterr().out)
    assert len(records) >= 2 and all({"name", "channels", "measured_range_nm", "source"} <= set(r) for r in records)
    assert main(["cameras"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == [r["name"] for r in records]
    bad = tmp_path / "cam.csv"
    bad.write_text("wavelength,r,g,b\n400,1,2\n")
    assert main(["cameras", "--camera", str(bad)]) == EXIT_BAD_INPUT
    (line,) = _err(capsys)
    assert line.startswith("ccnord cameras: error: ") and "cam.csv" in line


def test_spectral_overlay_refusals(tmp_path, capsys):
    out = tmp_path / "o.usda"
    out.write_text("mine")
    stage = tmp_path / "none.usda"
    assert main(["spectral-overlay", str(stage), "-o", str(out)]) == EXIT_BAD_INPUT
    assert _err(capsys) == [f"ccnord spectral-overlay: error: {out}: exists (use --force to overwrite)"]
    assert out.read_text() == "mine"
    assert main(["spectral-overlay", str(stage), "-o", str(out), "--force"]) == EXIT_BAD_INPUT
    assert _err(capsys) == [f"ccnord spectral-overlay: error: {stage}: no such stage file"]
    assert out.read_text() == "mine"
