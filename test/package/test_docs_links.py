"""Every relative link in the README, the docs and the other top-level Markdown pages
resolves: the file or folder it names exists in the repository, and a ``#fragment`` into a
Markdown page names one of that page's headings (as GitHub derives their anchors).  Links
with a scheme (https:, mailto:) are not followed.  No ROS, no network."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted([ROOT / "README.md", ROOT / "CONTRIBUTING.md", ROOT / "bench" / "README.md",
                *(ROOT / "docs").glob("*.md")])
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```.*?^```", re.M | re.S)
HEADING = re.compile(r"^#{1,6}\s+(.*?)\s*#*\s*$", re.M)


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, markup and punctuation dropped (letters,
    digits, '_', '-' and spaces kept), spaces to '-'."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text
    text = text.replace("`", "").strip().lower()
    text = "".join(c for c in text if c.isalnum() or c in "_- ")
    return text.replace(" ", "-")


def anchors(page: Path) -> set:
    text = FENCE.sub("", page.read_text())
    seen, out = {}, set()
    for h in HEADING.findall(text):
        a = anchor(h)
        n = seen.get(a, 0)
        seen[a] = n + 1
        out.add(a if n == 0 else f"{a}-{n}")
    return out


def links(page: Path):
    """(line number, target) of each Markdown link outside code blocks."""
    text = page.read_text()
    for block in FENCE.finditer(text):  # blank out code, keep line numbers
        text = text.replace(block.group(0), re.sub(r"[^\n]", " ", block.group(0)), 1)
    for m in LINK.finditer(text):
        yield text.count("\n", 0, m.start()) + 1, m.group(1)


def broken(page: Path, root: Path = ROOT) -> list:
    out = []
    for line, target in links(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # https:, mailto:, ...
            continue
        path, _, fragment = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        where = f"{page.relative_to(root)}:{line}: {target}"
        if not dest.exists():
            out.append(f"{where} (no such file)")
        elif fragment and dest.suffix == ".md" and fragment not in anchors(dest):
            out.append(f"{where} (no heading #{fragment} in {dest.relative_to(root)})")
    return out


def test_the_pages_exist():
    names = {p.relative_to(ROOT).as_posix() for p in PAGES}
    assert {"README.md", "CONTRIBUTING.md", "docs/README.md"} <= names
    assert len(names) >= 10, names


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page):
    assert not broken(page), "broken links:\n" + "\n".join(broken(page))


def test_the_check_finds_a_broken_link(tmp_path):
    """The check itself: a missing file and a missing heading are reported, a good link
    and an external one are not."""
    (tmp_path / "other.md").write_text("# Other page\n\n## A `code` heading, too\n")
    page = tmp_path / "page.md"
    page.write_text("[ok](other.md) [ok](other.md#a-code-heading-too) "
                    "[ext](https://example.org/x) [self](#title)\n# Title\n"
                    "[gone](missing.md) [bad](other.md#nowhere)\n"
                    "```\n[in code](ignored.md)\n```\n")
    found = broken(page, root=tmp_path)
    assert len(found) == 2, found
    assert "missing.md (no such file)" in found[0] and "#nowhere" in found[1]
