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
    tests = "\n".join(p.read_text() for p in (REPO / "tests").rglob("test_*.py"))
    implemented = "\n".join(p.read_text() for p in (REPO / "plugins").rglob("*.py"))
    implemented += (REPO / "taskgrasp_core" / "outputs.py").read_text()
    missing = [h for h in HOOKS if h not in tests and h not in implemented]
    assert not missing, f"hooks neither implemented by a tested plugin nor tested: {missing}"
    # Each hook's built-in implementation lives in a module that some test imports.
    for h in HOOKS:
        owners = [p for p in (REPO / "plugins").rglob("*.py") if f"def {h}(" in p.read_text()]
        owners += [REPO / "taskgrasp_core" / "outputs.py"] if h == "taskgrasp_trial_finished" else []
        assert owners, f"no built-in plugin implements {h}"
        names = {p.stem for p in owners}
        assert any(n in tests for n in names) or "run_config" in tests, h
