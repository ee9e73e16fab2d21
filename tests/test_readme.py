"""The README's quick start is what CI runs, and it names commands that exist."""

import re
from pathlib import Path

from quickster_hil.cli import SUBCOMMANDS

ROOT = Path(__file__).resolve().parents[1]


def quick_start_commands() -> list[str]:
    section = (ROOT / "README.md").read_text().split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.+?)\n```", section)


def test_quick_start_is_two_commands_and_ci_runs_the_test_one():
    commands = quick_start_commands()
    assert len(commands) == 2
    demo, tests = commands
    assert demo.endswith("quickster-hil demo")
    ci = (ROOT / ".ci" / "run").read_text()
    assert tests in ci.splitlines()


def test_readme_only_names_subcommands_that_exist():
    used = set(re.findall(r"quickster-hil ([a-z-]+)", (ROOT / "README.md").read_text()))
    assert used - {"demo"} <= set(SUBCOMMANDS), used - set(SUBCOMMANDS)
