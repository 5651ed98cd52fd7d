"""Dependencies point one way: core <- binding <- xsycon_env <- baselines <- CLI. Only
the application (xsycon_env/cli.py and commands.py) joins the library and the baselines."""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
APPLICATION = {"xsycon_env/cli.py", "xsycon_env/commands.py"}


def imported_modules(path: Path) -> set[str]:
    """Every module a Python file imports, at its top or inside a function."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def imports_of(package: str) -> dict[str, set[str]]:
    files = sorted((ROOT / package).rglob("*.py"))
    assert files, f"no Python files under {package}/"
    return {str(f.relative_to(ROOT)): imported_modules(f) for f in files}


def under(module: str, *packages: str) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


def test_the_library_never_imports_the_baselines_or_the_application():
    wrong = {
        f: sorted(m for m in mods if under(m, "baselines", "xsycon_env.cli", "xsycon_env.commands"))
        for f, mods in imports_of("xsycon_env").items()
        if f not in APPLICATION
    }
    assert not {f: m for f, m in wrong.items() if m}


def test_the_baselines_never_import_the_application():
    wrong = {
        f: sorted(m for m in mods if under(m, "xsycon_env.cli", "xsycon_env.commands"))
        for f, mods in imports_of("baselines").items()
    }
    assert not {f: m for f, m in wrong.items() if m}


def test_the_core_has_no_python_in_it():
    manifest = tomllib.loads((ROOT / "rust/xsycon-core/Cargo.toml").read_text())
    crates = set(manifest.get("dependencies", {}))
    assert not crates & {"pyo3", "numpy"}, crates
    sources = (ROOT / "rust/xsycon-core/src").rglob("*.rs")
    assert not [p for p in sources if "pyo3" in p.read_text()]
