"""Meta-tests that keep the plugin surface honest: every hook is tested and documented."""

from __future__ import annotations

import inspect
from pathlib import Path

from taskgrasp_core import hookspecs

REPO = Path(__file__).resolve().parents[2]
HOOKS = sorted(
    name
    for name, fn in inspect.getmembers(hookspecs, inspect.isfunction)
    if name.startswith("taskgrasp_") and hasattr(fn, "taskgrasp_spec")
)


def test_hooks_exist():
    assert "taskgrasp_register_simulators" in HOOKS and "taskgrasp_trial_finished" in HOOKS


def test_every_hook_is_documented():
    docs = (REPO / "docs" / "architecture.md").read_text()
    missing = [h for h in HOOKS if f"`{h}`" not in docs]
    assert not missing, f"hooks without an entry in docs/architecture.md: {missing}"


def test_every_hook_has_a_test():
    """Each hook has a built-in implementation, and the hook's own name appears in a test.

    Matching a module's name was too lenient: a new hook implemented in a tested module passed
    without any test calling it.
    """
    tests = "\n".join(
        p.read_text() for p in (REPO / "tests").rglob("test_*.py") if p.name != "test_meta.py"
    )
    sources = [*(REPO / "plugins").rglob("*.py"), REPO / "taskgrasp_core" / "outputs.py"]
    untested = []
    for h in HOOKS:
        owners = [p for p in sources if f"def {h}(" in p.read_text()]
        assert owners, f"no built-in plugin implements {h}"
        if h not in tests:
            untested.append(h)
    assert not untested, f"hooks named in no test: {untested}"
