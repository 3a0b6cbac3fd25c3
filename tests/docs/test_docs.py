"""The manual (docs/, an mdBook) and the README: the book builds, every relative link and
anchor resolves, the parameter reference matches the parameters the code has, the README
stays a front page, and the Foxglove layout names topics that exist."""

import json
import os
import re
import subprocess
from pathlib import Path

import yaml

from conftest import ROOT, binary

DOCS = ROOT / "docs" / "src"
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
HEADING = re.compile(r"^(#{1,6}) (.+)$")


def mdbook() -> str:
    path = os.environ.get("PERNAV_MDBOOK")
    if path:
        return path
    done = subprocess.run([ROOT / "scripts/mdbook"], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip()


def slug(heading: str) -> str:
    """mdBook's (and GitHub's) anchor of a heading."""
    text = re.sub(r"[`*_]|<[^>]+>", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set:
    found, fence = set(), False
    for line in path.read_text().splitlines():
        if line.startswith("```"):
            fence = not fence
        elif not fence and (m := HEADING.match(line)):
            found.add(slug(m.group(2)))
    return found


def links(path: Path):
    fence = False
    for n, line in enumerate(path.read_text().splitlines(), 1):
        if line.startswith("```"):
            fence = not fence
        elif not fence:
            for target in LINK.findall(line):
                yield n, target


def pages():
    return [ROOT / "README.md", *sorted(DOCS.glob("*.md"))]


def test_the_book_builds(tmp_path):
    done = subprocess.run([mdbook(), "build", ROOT / "docs", "--dest-dir", tmp_path / "book"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "ERROR" not in done.stderr and "WARN" not in done.stderr, done.stderr
    chapters = re.findall(r"\]\(([^)]+\.md)\)", (DOCS / "SUMMARY.md").read_text())
    for chapter in chapters:
        html = tmp_path / "book" / chapter.replace(".md", ".html")
        assert html.exists(), chapter
    # Figures the chapters show come along (docs/src/results links to results/).
    assert (tmp_path / "book/figures/replay_movers_collision.png").exists()
    assert (tmp_path / "book/results/table2/fig3.png").exists()


def test_every_chapter_is_in_the_summary():
    listed = set(re.findall(r"\]\(([^)]+\.md)\)", (DOCS / "SUMMARY.md").read_text()))
    present = {p.name for p in DOCS.glob("*.md")} - {"SUMMARY.md"}
    assert listed == present


def test_every_relative_link_and_anchor_resolves():
    broken = []
    for page in pages():
        for n, target in links(page):
            if re.match(r"[a-z]+:", target):
                continue
            path, _, frag = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.relative_to(ROOT)}:{n}: {target} (no such file)")
            elif frag and dest.suffix == ".md" and frag not in anchors(dest):
                broken.append(f"{page.relative_to(ROOT)}:{n}: {target} (no such heading)")
    assert not broken, "\n".join(broken)


def test_the_readme_is_a_front_page():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 200
    # The two commands, a picture, the headline table, the way into the book.
    assert "scripts/run" in readme and "scripts/test" in readme
    assert re.search(r"!\[[^\]]+\]\([^)]+\.(gif|png)\)", readme)
    assert "| DDQN+PER |" in readme
    assert "docs/src/parameters.md" in readme


def flatten(value, prefix=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from flatten(v, f"{prefix}{k}.")
    else:
        yield prefix[:-1]


def documented(section: str) -> set:
    text = (DOCS / "parameters.md").read_text()
    body = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    return set(re.findall(r"^\| `([^`]+)` \|", body, re.M))


def test_the_parameter_reference_lists_exactly_the_parameters_the_nodes_have():
    for node, argv in [("sim_stub", [binary("sim_stub"), "--print-config"]),
                       ("learner", [binary("learner"), "train", "--print-config"])]:
        done = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stderr
        real = set(flatten(yaml.safe_load(done.stdout)))
        doc = documented(node)
        assert real - doc == set(), f"{node}: parameters with no entry in docs/src/parameters.md"
        assert doc - real == set(), f"{node}: documented parameters that do not exist"


def test_the_foxglove_layout_shows_topics_the_nodes_publish():
    layout = json.loads((ROOT / "docs/foxglove-layout.json").read_text())
    panels = layout["configById"]
    assert any(k.startswith("3D!") for k in panels) and layout["layout"]
    named = set()
    for config in panels.values():
        named |= set(config.get("topics", {}))
        named |= {p["value"].split(".")[0] for p in config.get("paths", [])}
    recorded = {"/scan", "/odom", "/cmd_vel", "/goal_pose", "/map", "/tf", "/tf_static", "/movers", "/obstacles", "/trajectory"}
    assert named and named <= recorded, named - recorded
