"""The product speaks its own language: no tracker numbers or spec sections in what ships.

A user reads the package's docstrings, schemas, messages and report, the notebooks and the
README; they have never seen the project's issue tracker nor its internal specification, so
"issue 12" or "SPEC §3" tells them nothing. The check is the one in the project's charter,
``git grep -nIiE '\\bissues? ?#?[0-9]+|\\bissue-[0-9]+|SPEC ?§' -- src notebooks benchmarks README.md``,
widened to a word wrapped onto the next line, and run over the notebooks' cell sources (where
the JSON file splits a cell's text into one string per line).
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: "issue 12", "Issue #9", "issues 8", "issue-12", "SPEC §1", "SPEC section 3", across a line break too.
PROCESS_WORDS = re.compile(r"\bissues?\s*#?\s*[0-9]+|\bissue-[0-9]+|\bSPEC(?:\.md)?\s*(?:§|section\b|sec\.)", re.IGNORECASE)


def _shipped_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "src", "notebooks", "benchmarks", "README.md"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout
        names = out.split("\n")
    except (OSError, subprocess.CalledProcessError):  # a source tree without git
        names = [str(p.relative_to(ROOT)) for d in ("src", "notebooks", "benchmarks") for p in (ROOT / d).rglob("*")]
        names.append("README.md")
    return [ROOT / n for n in names if n and (ROOT / n).is_file()]


def _text(path: Path) -> str | None:
    """The text a reader sees in `path`, or None for a binary file."""
    data = path.read_bytes()
    if b"\0" in data:
        return None
    text = data.decode("utf-8", errors="replace")
    if path.suffix == ".ipynb":
        return "\n".join("".join(c.get("source", "")) for c in json.loads(text)["cells"])
    return text


def _hits(path: Path, root: Path = ROOT) -> list[str]:
    text = _text(path)
    if text is None:
        return []
    return [f"{path.relative_to(root)}:{text.count(chr(10), 0, m.start()) + 1}: {m.group()!r}"
            for m in PROCESS_WORDS.finditer(text)]


def test_no_process_words_in_the_product():
    files = _shipped_files()
    assert any(f.suffix == ".ipynb" for f in files) and any(f.name == "README.md" for f in files)
    hits = [h for f in files for h in _hits(f)]
    assert not hits, "process words in the product:\n" + "\n".join(hits)


@pytest.mark.parametrize("text", [
    "the targets of issue 12", "Issue #9", "(issue\n  11's target)", "issue-12 targets", "SPEC §1",
    "spec § 3", "SPEC section 3", "SPEC.md section 2",
])
def test_the_check_catches_each_form(tmp_path, text):
    f = tmp_path / "m.py"
    f.write_text(f'"""{text}"""\n', encoding="utf-8")
    nb = tmp_path / "n.ipynb"  # a cell's text split into one string per line, as Jupyter stores it
    cut = len(text) // 2
    nb.write_text(json.dumps({"cells": [{"cell_type": "markdown", "source": [text[:cut], text[cut:]]}]}))
    assert len(_hits(f, tmp_path)) == 1 and len(_hits(nb, tmp_path)) == 1


@pytest.mark.parametrize("text", ["tissue 3", "issued 2 warnings", "the offset-free targets", "§ 4.1", "a special section 3"])
def test_the_check_lets_ordinary_words_pass(text):
    assert PROCESS_WORDS.search(text) is None
