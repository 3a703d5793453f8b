"""The example test in README "Testing your stack against these nodes" runs as it is
written there: extracted into a file of its own, outside this tree (no conftest of
ours), and run by a pytest of its own, which finds the fixtures through the installed
plugin alone."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## Testing your stack against these nodes"


def readme_example() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "one python block in the section"
    return blocks[0]


def test_the_readme_example_is_short_and_a_test():
    code = readme_example()
    assert len([line for line in code.splitlines() if line.strip()]) <= 10
    assert re.search(r"^def test_\w+\(piezo_graph, ros_probe\):", code, flags=re.M)


def test_the_readme_example_passes(ros_env, tmp_path):
    (tmp_path / "test_example.py").write_text(readme_example(), encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_example.py"],
        cwd=tmp_path,
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=600,  # hang guard
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "1 passed" in out.stdout
