"""Every example of docs/api.md runs and passes its own checks (each ends in ``main()``)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

API = Path(__file__).resolve().parents[1] / "docs" / "api.md"
_BLOCK = re.compile(r"^## (?P<title>[^\n]+)\n.*?^```python\n(?P<code>.*?)^```", re.DOTALL | re.MULTILINE)


def examples() -> list[tuple[str, str]]:
    found = [(m["title"], m["code"]) for m in _BLOCK.finditer(API.read_text())]
    # one block per section, and no python block outside one
    assert len(found) == API.read_text().count("```python"), "a python block outside a '## ' section"
    return found


def test_every_area_has_an_example():
    titles = " ".join(t.lower() for t, _ in examples())
    for area in ("kinematics", "dynamics", "calibration", "trajectories", "cartesian", "planning", "pick", "can"):
        assert area in titles, area


@pytest.mark.timeout(180)
@pytest.mark.parametrize(("title", "code"), examples(), ids=[t.split(":")[0] for t, _ in examples()])
def test_example_runs(title, code, tmp_path):
    """Each example runs as a user runs it: a script of its own, in a fresh interpreter, from another folder.
    (In the test process an example would start from whatever the tests before it left: OMPL takes its seed
    once a process, so a seeded plan there depends on the tests that ran first.)"""
    import subprocess
    import sys

    assert 'if __name__ == "__main__":\n    main()' in code, f"{title}: no main() entry point"
    assert "assert" in code, f"{title}: the example checks nothing"
    script = tmp_path / "example.py"
    script.write_text(code)
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, f"docs/api.md: {title}: exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"


def test_readme_python_blocks_run(capsys):
    """The README's short example runs as printed."""
    readme = (API.parents[1] / "README.md").read_text()
    blocks = re.findall(r"^```python\n(.*?)^```", readme, re.DOTALL | re.MULTILINE)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {"__name__": "__main__"})
    assert "success" in capsys.readouterr().out


def _anchors(md: str) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    out = set()
    for h in re.findall(r"^#+ (.+)$", md, re.MULTILINE):
        out.add(re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-"))
    return out


def test_relative_links_resolve():
    """Every relative link of README.md and docs/*.md names a file that exists (and a heading of it)."""
    root = API.parents[1]
    bad, checked = [], 0
    for page in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        text = re.sub(r"```.*?```", "", page.read_text(), flags=re.DOTALL)
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+://", target):
                continue
            checked += 1
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                bad.append(f"{page.name}: {target}")
            elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest.read_text()):
                bad.append(f"{page.name}: {target} (no such heading)")
    assert not bad, bad
    assert checked > 20  # the README's docs index alone has 11
