"""Where the repository is, for tests that read its configs, layouts and examples or run its commands."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
"""The repository root (the directory holding pyproject.toml)."""

CONFIGS = ROOT / "configs"
"""The shipped vehicle configs (``hummingbird.toml``, ``sih_quadx.toml`` ...)."""
