"""``ccnord demo`` end to end on a tiny dataset, and the progress bars (issue 16)."""

from __future__ import annotations

import csv

from ccnord_usd.progress import progress
from tests.conftest import run_ccnord


def test_demo_runs_every_step_and_reuses_its_dataset(tmp_path):
    out = tmp_path / "demo"
    r = run_ccnord("demo", str(out), "--scenes", "1", "--resolution", "48x32", "--seed", "5")
    assert r.returncode == 0, r.stdout + r.stderr
    steps = [ln.split()[2] for ln in r.stdout.splitlines() if ln.startswith("$ ccnord ")]
    assert steps == ["generate", "render", "verify", "benchmark", "stats"]
    for name in ("benchmark.md", "benchmark.csv", "stats.md", "contact_sheet.png"):
        assert (out / "reports" / name).is_file(), name
    with open(out / "reports" / "benchmark.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows  # one row per method and image subset at least
    # a rerun with the same arguments reuses the dataset (no generate step)
    again = run_ccnord("demo", str(out), "--scenes", "1", "--resolution", "48x32", "--seed", "5")
    assert again.returncode == 0, again.stdout + again.stderr
    assert "reusing the dataset" in again.stdout and "$ ccnord generate" not in again.stdout
    # other arguments on that folder: refused in one line, exit 2, nothing replaced
    other = run_ccnord("demo", str(out), "--scenes", "1", "--resolution", "48x32", "--seed", "6")
    assert other.returncode == 2
    assert len(other.stderr.strip().splitlines()) == 1 and "--force" in other.stderr


def test_progress_yields_every_item_and_draws_a_bar_on_stderr(capsys):
    assert list(progress(iter(range(5)), total=5, desc="scenes", quiet=True)) == [0, 1, 2, 3, 4]
    quiet = capsys.readouterr()
    assert quiet.out == "" and quiet.err == ""
    assert list(progress(range(3), total=3, desc="render")) == [0, 1, 2]
    err = capsys.readouterr().err
    assert "render" in err and "3/3" in err  # the final state of the bar: count of total
    assert list(progress([], desc="none")) == []
