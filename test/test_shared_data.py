"""The real-data tests need ``../shared/data/yan9a``: skipped without it on a developer's
machine, failed without it in CI (``CI=true``), through the ``yan9a_dir`` fixture of
test/conftest.py.  Checked by running one real-data file in a pytest subprocess with
``PIEZO_OPENLOOP_SHARED_DATA`` pointing at an empty folder (the fixture fails or skips
at set-up, before any identification runs)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _run_real_data_tests(shared: Path, ci: str | None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    env["PIEZO_OPENLOOP_SHARED_DATA"] = str(shared)
    if ci is not None:
        env["CI"] = ci
    cmd = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", "-p", "no:xdist", "-q"]
    cmd += ["-rfEs", "test/identify/test_real_data.py"]
    return subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)


def test_missing_data_fails_in_ci(tmp_path):
    out = _run_real_data_tests(tmp_path, "true")
    assert out.returncode != 0, out.stdout
    assert "CI=true: measured data" in out.stdout
    summary = out.stdout.strip().splitlines()[-1]
    assert "2 errors" in summary and "passed" not in summary and "skipped" not in summary


def test_missing_data_skips_outside_ci(tmp_path):
    out = _run_real_data_tests(tmp_path, None)
    assert out.returncode == 0, out.stdout + out.stderr
    summary = out.stdout.strip().splitlines()[-1]
    assert "2 skipped" in summary and "failed" not in summary and "error" not in summary
