"""The repository is self-contained: no file points at material a user does not have (internal specs or the
paper's text file), so every convention and default is in the project's own docs (docs/conventions.md)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# built from pieces so that this file does not match itself
PATTERN = re.compile("|".join(["shared" + "/", "MODEL" + r"\.md", "000_" + "3b44e940", "[Ss]eed" + r"\s+paper"]))
SKIP = {".git", ".ci-venv", "build", "dist", "_build", "generated", "auto_examples", "__pycache__", "out"}


def test_no_reference_to_files_outside_the_repository() -> None:
    hits = []
    for path in ROOT.rglob("*"):
        rel = path.relative_to(ROOT)
        if any(part in SKIP or part.endswith(".egg-info") for part in rel.parts) or not path.is_file():
            continue
        if path.suffix not in (".py", ".md", ".toml", ".html", ".rst", ".txt", ".cfg", ".sh", ".csv") and \
                path.name not in ("run", "docs"):
            continue
        text = path.read_text(errors="replace")
        # the whole text, so that a phrase broken across two lines (or a comment's continuation) is found too
        for m in PATTERN.finditer(text):
            i = text.count("\n", 0, m.start()) + 1
            hits.append(f"{rel}:{i}: {text.splitlines()[i - 1].strip()[:100]}")
    assert not hits, "files cite material users do not have:\n" + "\n".join(hits)
