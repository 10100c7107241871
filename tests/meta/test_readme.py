"""The README's Quickstart holds exactly two shell commands, and .ci/run calls the test one."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _quickstart_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quickstart", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", section, flags=re.S)
    return [line.strip() for b in blocks for line in b.strip().splitlines() if line.strip()]


def test_quickstart_has_two_commands_and_ci_runs_the_test_one():
    """The README's Quickstart bash blocks hold exactly two commands, the first running training.train and the second
    pytest, and that second command is a line of .ci/run."""
    cmds = _quickstart_commands()
    assert len(cmds) == 2, cmds
    assert "training.train" in cmds[0]
    assert "pytest" in cmds[1]
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert cmds[1] in [line.strip() for line in ci]
