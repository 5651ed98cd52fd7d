"""The Python examples of the README and of docs/integrations.md run as written, each in
a fresh namespace (so the docs cannot drift from the code)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = {"README.md": 3, "docs/integrations.md": 6}  # page: at least this many examples
EXAMPLES = [
    (page, k, code)
    for page in PAGES
    for k, code in enumerate(re.findall(r"```python\n(.*?)```", (ROOT / page).read_text(), flags=re.S))
]


@pytest.mark.parametrize("page", PAGES)
def test_the_page_has_its_examples(page):
    assert sum(p == page for p, _, _ in EXAMPLES) >= PAGES[page]


@pytest.mark.timeout(300)
@pytest.mark.parametrize(
    "page, index, code",
    [
        # An example that starts Ray (on 127.0.0.1) runs with the other Ray tests (conftest.py).
        pytest.param(p, k, code, id=f"{p}#{k}", marks=[pytest.mark.ray] if "import ray" in code else [])
        for p, k, code in EXAMPLES
    ],
)
def test_example_runs(page, index, code):
    exec(compile(code, f"{page} example {index}", "exec"), {"__name__": f"example_{index}"})
