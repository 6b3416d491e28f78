"""The documentation's relative links point to files and headings that exist.

Every relative link in README.md, docs/*.md and benchmarks/README.md must name
an existing file, and a link with ``#anchor`` into a Markdown file must match one
of its headings by GitHub's rule (lower case, punctuation dropped, spaces to
hyphens, a repeated heading gets ``-1``, ``-2``, ...).
"""

import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "README.md"]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.S | re.M)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    return "".join("-" if ch == " " else ch for ch in text
                   if ch in "-_ " or unicodedata.category(ch)[0] in "LN")


def anchors(page: Path) -> set[str]:
    found, seen = set(), {}
    for line in FENCE.sub("", page.read_text(encoding="utf-8")).splitlines():
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            s = slug(m.group(1))
            n = seen.get(s, 0)
            seen[s] = n + 1
            found.add(s if n == 0 else f"{s}-{n}")
    return found


def relative_links(page: Path) -> list[str]:
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    return [t for t in LINK.findall(text) if not re.match(r"[a-z][a-z0-9+.-]*:", t)]


def test_slug_follows_githubs_rule():
    # Reference: the anchors GitHub gives these headings of docs/ pages.
    assert slug("The `filtered_content` flag") == "the-filtered_content-flag"
    assert slug("In the report and `summary.json`") == "in-the-report-and-summaryjson"
    assert slug("The bundled robot (PR1)") == "the-bundled-robot-pr1"
    assert slug("The ball screws' roll moment τ_id against the paper") == \
        "the-ball-screws-roll-moment-τ_id-against-the-paper"


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_relative_links_resolve(page):
    # Fails on a link to a moved or renamed page, or to a heading that changed.
    broken = []
    for target in relative_links(page):
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target}: no such file")
        elif anchor and (dest.suffix != ".md" or anchor not in anchors(dest)):
            broken.append(f"{target}: no such heading")
    assert broken == [], broken


def test_docs_index_lists_every_page():
    # Fails if a page in docs/ is missing from docs/index.md.
    listed = {Path(t.partition("#")[0]).name for t in relative_links(ROOT / "docs" / "index.md")}
    pages = {p.name for p in (ROOT / "docs").glob("*.md")} - {"index.md"}
    assert pages - listed == set()


def test_cited_tests_exist():
    # Fails if a page names a test file or test (tests/test_x.py::test_y) that was
    # renamed or removed.
    cited = set()
    for page in PAGES:
        cited |= set(re.findall(r"tests/(test_\w+\.py)(?:::(test_\w+))?", page.read_text(encoding="utf-8")))
    assert cited
    missing = [f"{f}::{t}" if t else f for f, t in sorted(cited)
               if not (ROOT / "tests" / f).is_file()
               or (t and f"def {t}(" not in (ROOT / "tests" / f).read_text(encoding="utf-8"))]
    assert missing == []
