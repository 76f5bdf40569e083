"""The repository speaks of the software only, not of how the work on it was organised.

Every tracked text file is searched for words that belong to the history of the work:
work sessions, tracker issues ("issue 12", "#12", "the issue's ..."), the people's roles
("lead", "engineer") and commit ids in prose (a 7-40 digit hex word).  History lives in
``git log``.  A technical use of such a word (the Chrome DevTools protocol's sessions,
pytest's test session) is allowed by :data:`ALLOW`, each entry with its reason.

On failure the message lists every hit as ``file:line: rule 'word'`` with the line, so a
hit is fixed by rephrasing that line (state the fact, the machine and the date instead).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

#: rule name -> pattern (case-insensitive).  Each names a way of referring to the work
#: rather than the software.
RULES = {
    "session": r"\bsessions?\b",
    "issue": r"\bissues?\s*(?:#\s*)?\d+|\bissue's\b|\bissue-|\b(?:the|this|that|an|earlier|previous)\s+issues?\b",
    "#N": r"(?:^|(?<=[\s(\[,;]))#\d{1,4}\b(?![0-9a-f])",
    "lead": r"\bthe lead\b(?!\s+(?:to|into|in|time|up)\b)|\blead's\b|\blead\s+(?:engineer|developer)s?\b",
    "engineer": r"\bengineers?\b|\bengineer's\b",
    # a hex word of 7-40 digits with a digit and a letter, not inside quotes (digests in
    # code and data are quoted), not part of a path, name or number
    "commit id": r"(?<![\w./'\"-])(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}(?![\w'\"-])",
}
_RULES = {name: re.compile(p, re.IGNORECASE) for name, p in RULES.items()}

#: Technical uses: (path glob, rule, pattern the matched line must contain, why).
ALLOW = [
    ("harness/report/browser.py", "session", r"session", "Chrome DevTools protocol sessions (sessionId)"),
    ("tests/*.py", "session", r"\btest session\b", "pytest's test session"),
    ("*.css", "#N", r"#[0-9a-f]{3,8}\b", "CSS colours"),
    ("*.js", "#N", r"#[0-9a-f]{3,8}\b", "CSS colours"),
    ("*.html", "#N", r"#[0-9a-f]{3,8}\b", "CSS colours"),
    ("tests/test_words.py", "*", r"", "this test names the words it looks for"),
]

#: Files that are not text or not ours to word (binary formats are skipped by content).
SKIP_SUFFIXES = {".png", ".jpg", ".jpeg", ".exr", ".npz", ".npy", ".ply", ".serialized", ".bin", ".pdf", ".gz"}


def _tracked_files(root: Path = ROOT) -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True, timeout=60)
    except (OSError, subprocess.CalledProcessError) as exc:
        pytest.fail(f"the word test needs a git checkout (git ls-files failed: {exc})")
    files = []
    for rel in out.stdout.decode().split("\0"):
        p = root / rel
        if rel and p.suffix.lower() not in SKIP_SUFFIXES and not p.is_symlink() and p.is_file():
            files.append(p)
    return files


def _allowed(rel: str, rule: str, line: str) -> bool:
    from fnmatch import fnmatch

    return any(
        fnmatch(rel, glob) and (r == "*" or r == rule) and re.search(pat, line, re.IGNORECASE)
        for glob, r, pat, _why in ALLOW
    )


def find_words(text: str, rel: str = "") -> list[tuple[int, str, str, str]]:
    """``(line number, rule, matched word, line)`` of every hit in ``text`` not allowed for ``rel``."""
    hits = []
    for n, line in enumerate(text.splitlines(), 1):
        for rule, rx in _RULES.items():
            for m in rx.finditer(line):
                if not _allowed(rel, rule, line):
                    hits.append((n, rule, m.group(0), line.strip()))
    return hits


def test_no_words_about_how_the_work_was_organised():
    hits = []
    for path in _tracked_files():
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue  # binary
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            continue
        rel = path.relative_to(ROOT).as_posix()
        hits += [f"{rel}:{n}: {rule} {word!r}: {line[:140]}" for n, rule, word, line in find_words(text, rel)]
    if hits:
        pytest.fail(
            f"{len(hits)} place(s) speak of how the work was organised (sessions, issue numbers, "
            "lead/engineer, commit ids); rephrase each as a fact about the software (with machine "
            "and date for a figure), or, for a technical use of the word, add an entry with its "
            "reason to ALLOW in tests/test_words.py:\n" + "\n".join(hits),
            pytrace=False,
        )


@pytest.mark.parametrize(
    "text",
    [
        "measured in session 5",
        "two sessions ago",
        "see issue 13",
        "(issues 2-5)",
        "fixed in #12",
        "the issue's 342-byte alias bomb",
        "the issue-size figures",
        "not in this issue",
        "timed by the lead",
        "the lead's figure",
        "the Mitsuba engineer's closed form",
        "with 5 other engineers",
        "at commit 0807b92",
        "before 8d63cd4, after",
        "main 8b773d6",
    ],
)
def test_rules_catch_organisational_words(text):
    assert find_words(text, "docs/X.md"), text


@pytest.mark.parametrize(
    "text",
    [
        "this may lead to a bias",
        "leading zeros",
        "Scientific and Engineering Computation",
        "colour #1f77b4",
        'digest "ffd5cf952ec143447630c591f3669837"',
        "sha256 of the file",
        "tissues",
        "a 1e-10 floor",
        "renders/cornell-box--embree/abc1234f.exr",
        "the deadbeef value",
        "reissued",
        "1234567 samples",
    ],
)
def test_rules_leave_ordinary_words_alone(text):
    assert not find_words(text, "docs/X.md"), find_words(text, "docs/X.md")


def test_allow_list_is_specific():
    line = 'pipe.send("Page.navigate", {"url": url}, session=sess)'
    assert find_words(line, "harness/other.py") and not find_words(line, "harness/report/browser.py")
    assert not find_words("before any test of the test session imports them", "tests/test_x.py")
    assert find_words("before any test of the test session imports them", "docs/X.md")
