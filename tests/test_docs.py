"""The docs hold no machine's absolute paths, and docs/README.md indexes every page of docs/."""

import re
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1] / "docs"
ABSOLUTE = re.compile(r"""(^|[\s"'`(=])/(tmp|work|root|home|Users|var|mnt|opt)/""")


def test_no_absolute_paths_in_docs():
    hits = [f"{p.relative_to(DOCS)}:{i + 1}" for p in sorted(DOCS.rglob("*")) if p.suffix in (".md", ".json", ".toml")
            for i, line in enumerate(p.read_text().splitlines()) if ABSOLUTE.search(line)]
    assert hits == []


def test_docs_readme_links_every_page():
    index = (DOCS / "README.md").read_text()
    assert all(f"({p.name})" in index for p in DOCS.glob("*.md") if p.name != "README.md")
