from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
REFERENCE = ROOT.parent / "shared" / "reference" / "netlogo_runs_calibration.csv"


def env_config_files() -> list[Path]:
    """Every env/model config in configs/ (sweep and training files excluded)."""
    files = []
    for p in sorted(CONFIGS.rglob("*.toml")):
        text = p.read_text()
        if "[sweep]" in text or p.parent.name == "train":
            continue
        files.append(p)
    return files


@pytest.fixture
def reference_path() -> Path:
    if not REFERENCE.exists():
        pytest.skip(f"reference table not present at {REFERENCE}")
    return REFERENCE
