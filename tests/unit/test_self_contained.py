"""The repository a user clones stands on its own: no file points to notes outside it (the team's shared notes
directory, a machine's absolute checkout path). What the code relies on is said in its own docstrings and docs/."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

from tests.harness.paths import ROOT

#: a pointer out of the clone: the sibling notes directory, or a path on the machine the code was written on
OUTSIDE = re.compile(r"\.\./shared|shared/notes|/work/(?:shared|main|wt)\b")
#: file kinds that hold text a reader follows (code, docs, configs, scripts)
TEXT = {".py", ".md", ".toml", ".txt", ".json", ".sh", ".cfg", ".ini", ".yml", ".yaml", ""}
SKIP_DIRS = {".git", "__pycache__", "logs", "build", "dist", ".venv", ".pytest_cache", ".ruff_cache"}


def repository_files() -> list[Path]:
    """The files git tracks or would track (in a checkout), else every file below the root outside ``SKIP_DIRS``."""
    if shutil.which("git") and (ROOT / ".git").exists():
        run = subprocess.run(
            ["git", "-C", str(ROOT), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
            capture_output=True,
            check=True,
        )
        return [ROOT / name for name in run.stdout.decode().split("\0") if name]
    return [p for p in ROOT.rglob("*") if p.is_file() and not SKIP_DIRS & set(p.relative_to(ROOT).parts)]


def test_no_file_points_outside_the_repository() -> None:
    this = Path(__file__).resolve()
    found = []
    for path in repository_files():
        if path.suffix not in TEXT or not path.is_file() or path.resolve() == this:
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:100]}")
    assert not found, "files that point outside the clone:\n" + "\n".join(found)


def test_the_check_finds_each_kind_of_pointer() -> None:
    sibling = "/".join(("see ..", "shared", "notes", "px4.md"))  # built, so this file does not hold the pointer
    for line in (sibling, "(/work/shared/notes/zenoh.md)", "cd /work/main && make"):
        assert OUTSIDE.search(line), line
    assert not OUTSIDE.search("docs/px4.md#px4-behaviours-tiltlink-relies-on")
