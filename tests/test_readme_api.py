"""The Python API example of docs/python-api.md (moved there from the README) runs as
written (from the repository root's point of view: it reads docs/examples/spin_leaves.py and
writes into runs/api-demo/, git-ignored)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_example() -> str:
    section = ROOT.joinpath("docs", "python-api.md").read_text().split("# The Python API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_python_example_runs_as_written(tmp_path):
    (tmp_path / "docs" / "examples").mkdir(parents=True)
    shutil.copy(ROOT / "docs" / "examples" / "spin_leaves.py", tmp_path / "docs" / "examples")
    script = tmp_path / "example.py"
    script.write_text(readme_example())
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines == ["9 nodes", '<Sequence name="OutAndBack">', "succeeded True", "True",
                     "1.0 ['succeeded', 'succeeded']"]
    # Into the git-ignored runs/, not a new folder beside the checkout's tracked files.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["docs", "example.py", "runs"]
    exported = (tmp_path / "runs" / "api-demo" / "exported.xml").read_text()
    assert '<Action ID="Spin">' in exported and '<input_port name="degrees" type="double">' in exported
