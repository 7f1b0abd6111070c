"""Shared fixtures: every canonical object built once per test session."""

from __future__ import annotations

import pytest

from taskgrasp_plugins.objects import library


@pytest.fixture(scope="session")
def canonical_objects():
    """{(class, instance): ObjectModel} for all canonical instances of all classes."""
    out = {}
    for cls_name, factory in library.generated_classes().items():
        for inst in library.canonical_instances(cls_name):
            out[(cls_name, inst)] = factory(instance=inst)
    return out


@pytest.fixture(scope="session")
def mug():
    """pybullet_data's mug, loaded through its spec."""
    return library.make_cup(instance="pybullet_mug")
