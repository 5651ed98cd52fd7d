from __future__ import annotations

import os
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
        # A checkout without shared/ may skip; CI must not pass without the fidelity check.
        if os.environ.get("CI"):
            pytest.fail(f"CI: the reference table is missing at {REFERENCE}")
        pytest.skip(f"reference table not present at {REFERENCE}")
    return REFERENCE


# Property tests: a fast, repeatable profile for CI and everyday runs; a thorough one on
# demand (HYPOTHESIS_PROFILE=thorough).
try:
    from hypothesis import HealthCheck, settings

    settings.register_profile(
        "ci", max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
    )
    settings.register_profile("thorough", max_examples=2000, deadline=None)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
except ImportError:  # hypothesis is in the test extra; without it the property tests skip
    pass
