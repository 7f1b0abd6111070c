"""Docs stay true to the configs: every setting of every shipped config file is documented."""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[2]
CONF = Path(str(resources.files("taskgrasp_conf")))
DOCS = "\n".join(p.read_text() for p in (REPO / "docs").glob("*.md"))


def _keys(node: object) -> list[str]:
    """Every key of a config file, nested ones included, except Hydra's own settings."""
    if not isinstance(node, dict):
        return []
    out = []
    for k, v in node.items():
        if k in ("defaults", "hydra"):
            continue
        out.append(str(k))
        out += _keys(v)
    return out


# conf/hydra/ holds launcher settings: Hydra plugins' own keys, documented by the plugins
# (docs/sweeps.md names the ones taskgrasp sets), as the hydra: node of any file is skipped.
@pytest.mark.parametrize(
    "path",
    sorted(
        p
        for p in CONF.rglob("*.yaml")
        if p.parent.name != "experiment" and "hydra" not in p.relative_to(CONF).parts
    ),
    ids=str,
)
def test_every_config_key_is_documented(path):
    data = yaml.safe_load(path.read_text()) or {}
    # Documented as `key` or by its dotted path, e.g. `object.scale_range`.
    missing = [k for k in _keys(data) if not re.search(rf"`(?:[\w.]+\.)?{re.escape(k)}`", DOCS)]
    assert not missing, f"{path.relative_to(CONF)}: keys without a docs/ entry: {missing}"
