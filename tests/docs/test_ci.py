"""CI runs the README's test command, and stops with an error when it fails."""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_ci_runs_the_readme_test_command_and_fails_when_it_fails():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    command = next(line for line in readme.splitlines() if "python -m pytest" in line)
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    line = next(line for line in ci.splitlines() if line.startswith(command))
    # regression: under `set -e` a failure inside an && list does not stop a script,
    # so a failing test run went on to the README example and ended with exit 0
    failing = line.replace("python -m pytest", "false").replace("pip install", "true")
    failing = failing.replace('python -c "import torch"', "true")
    run = subprocess.run(["bash", "-c", f"set -euo pipefail\n{failing}\necho went-on"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode != 0 and "went-on" not in run.stdout
