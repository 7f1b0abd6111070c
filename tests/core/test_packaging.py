"""Every folder of plugins/ and conf/ is a listed package, so a wheel carries its files."""

from __future__ import annotations

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_every_source_and_config_folder_is_packaged():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())
    listed = set(project["tool"]["setuptools"]["packages"])
    mapping = project["tool"]["setuptools"]["package-dir"]
    missing = []
    for name, folder in mapping.items():
        root = REPO / folder
        for d in [root, *root.rglob("*")]:
            if d.is_dir() and d.name != "__pycache__" and any(d.iterdir()):
                rel = d.relative_to(root).parts
                package = ".".join((name, *rel))
                if package not in listed:
                    missing.append(package)
    assert not missing, f"add to [tool.setuptools] packages in pyproject.toml: {missing}"
