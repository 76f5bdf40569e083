"""The README stays a page for users, and the documentation's relative links resolve."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: what a new user reads before the docs index; the rest belongs in docs/
README_MAX_LINES = 180
_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def _docs() -> list[Path]:
    return [
        ROOT / "README.md",
        *sorted((ROOT / "docs").glob("*.md")),
        ROOT / "samplers" / "NOTES.md",
        ROOT / "harness" / "report" / "NOTES.md",
    ]


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}): move detail into docs/"


def test_relative_links_resolve():
    broken = []
    for page in _docs():
        for n, line in enumerate(page.read_text().splitlines(), 1):
            for target in _LINK.findall(line):
                if "://" in target or target.startswith("mailto:"):
                    continue
                if not (page.parent / target).exists():
                    broken.append(f"{page.relative_to(ROOT)}:{n}: {target}")
    assert not broken, "links to files that do not exist:\n" + "\n".join(broken)
