"""Shared fixtures: config composition through Hydra's compose API, as the CLI does."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from omegaconf import DictConfig

sys.path.insert(0, str(Path(__file__).parent))  # for tests/synthetic.py
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def compose() -> Callable[..., DictConfig]:
    """Compose the app's config from overrides, with the console script's default selection."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module

    from taskgrasp_core.config import register_schemas, with_default_selection

    register_schemas()

    def _compose(*overrides: str) -> DictConfig:
        with initialize_config_module(config_module="taskgrasp_conf", version_base="1.3"):
            return hydra_compose(
                config_name="config", overrides=with_default_selection(list(overrides))
            )

    return _compose
