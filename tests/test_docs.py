"""The documentation stays navigable: a short README, pages that exist, links that resolve, and
results pages that name the commit their figures came from. Fast: reads files only."""

import functools
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README_MAX_LINES = 300
# a markdown link or image, [text](target) or ![alt](target); the target up to a space or ")"
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
COMMIT = re.compile(r"commit `[0-9a-f]{7,}`")


def _pages() -> list[Path]:
    return [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]


def _prose(text: str) -> str:
    """The text outside fenced code blocks (a link inside a code block is not a link)."""
    return re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES})"


def test_docs_pages_exist():
    for page in [
        "third_party.md",
        "speed.md",
        "grading.md",
        "run_folders.md",
        "human.md",
        "videos.md",
        "tasks/pusher_reach.md",
        "tasks/pusher_push.md",
        "studies/reach.md",
        "studies/push.md",
        "studies/sparse.md",
        "studies/interventions.md",
        "studies/learned_reward.md",
    ]:
        assert (DOCS / page).is_file(), f"docs/{page} is missing"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_docs_relative_links_resolve(page):
    broken = []
    for target in LINK.findall(_prose(page.read_text())):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # a URL (https:, mailto:) or an anchor on the same page
        path = target.split("#", 1)[0]
        if not (page.parent / path).exists():
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)}: links to missing files: {broken}"


@functools.cache
def _anchors(page: Path) -> frozenset[str]:
    """The heading anchors GitHub gives a page: lower case, punctuation dropped, spaces to
    hyphens, a repeated heading suffixed -1, -2, ... (headings inside code blocks are not
    headings). Cached: a page is read once however many links point into it."""
    anchors, times = set(), {}
    for m in re.finditer(r"^#{1,6}[ \t]+(.*?)[ \t#]*$", _prose(page.read_text()), flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
        n = times.get(slug, 0)
        times[slug] = n + 1
        anchors.add(f"{slug}-{n}" if n else slug)
    return frozenset(anchors)


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_docs_anchors_resolve(page):
    broken = []
    for target in LINK.findall(_prose(page.read_text())):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or "#" not in target:
            continue
        path, anchor = target.split("#", 1)
        linked = (page.parent / path).resolve() if path else page
        if linked.suffix == ".md" and linked.is_file() and anchor not in _anchors(linked):
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)}: links to missing headings: {broken}"


def test_docs_anchors_follow_githubs_rule(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("# The 30 % case: a, b\n```\n# not a heading\n```\n## Again\n## Again\n")
    assert _anchors(page) == {"the-30--case-a-b", "again", "again-1"}


def test_docs_results_pages_name_their_commit():
    pages = [*sorted((DOCS / "studies").glob("*.md")), DOCS / "speed.md"]
    assert len(pages) >= 6
    missing = [str(p.relative_to(ROOT)) for p in pages if not COMMIT.search(p.read_text())]
    assert not missing, f"pages without a line naming a commit `<hash>`: {missing}"


def test_docs_no_tracked_file_cites_the_internal_spec():
    needle = "SPEC" + ".md"  # built from two parts, so this file does not contain it
    cmd = ["git", "ls-files", "-z"]
    try:
        out = subprocess.run(cmd, cwd=ROOT, capture_output=True, check=True, timeout=60).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    files = out.decode().split("\0")
    citing = []
    for name in filter(None, files):
        path = ROOT / name
        if not path.is_file():
            continue  # deleted in the working tree, not yet in the index
        if needle.encode() in path.read_bytes():
            citing.append(name)
    assert not citing, f"files citing {needle}: {citing}"
