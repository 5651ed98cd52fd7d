"""Every example of docs/integrations.md runs as written (each in a fresh namespace)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

PAGE = Path(__file__).resolve().parents[1] / "docs" / "integrations.md"
SNIPPETS = re.findall(r"```python\n(.*?)```", PAGE.read_text(), flags=re.S)


def test_the_integrations_has_snippets():
    assert len(SNIPPETS) >= 5


@pytest.mark.timeout(300)
@pytest.mark.parametrize("index", range(len(SNIPPETS)))
def test_integrations_snippet_runs(index, capsys):
    code = SNIPPETS[index]
    exec(compile(code, f"integrations.md example {index}", "exec"), {"__name__": f"integrations_{index}"})
