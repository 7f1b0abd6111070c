"""Side profiles of the canonical spoons before (commit 47984ff) and now.

Writes docs/figures/spoon_profile.png. Run from the repository root (needs git):
``.venv/bin/python tools/spoon_profile_figure.py``.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from types import ModuleType

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from taskgrasp_plugins.objects import spoon  # noqa: E402

OLD_COMMIT = "47984ff"
NOTE = (
    "shaded: below the old fingertip floor (3 mm above the table); the Panda's pad face "
    "spans 17.5 mm up from its tip, which may now rest on z = 0"
)


def old_spoon_module() -> ModuleType:
    """The spoon generator as it was at ``OLD_COMMIT``."""
    text = subprocess.run(
        ["git", "show", f"{OLD_COMMIT}:plugins/objects/spoon.py"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as fh:
        fh.write(text)
    spec = importlib.util.spec_from_file_location("old_spoon", fh.name)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["old_spoon"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def main() -> None:
    old = old_spoon_module()
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.2), sharex=True)
    names = ["canonical_0", "canonical_1", "canonical_2"]
    for ax, name in zip(axes, names, strict=True):
        for mod, colour, label in ((old, "0.6", "before (slab)"), (spoon, "tab:blue", "now")):
            V = mod.make_spoon(instance=name).vertices_obj
            x_mm = (V[:, 0] - V[:, 0].min()) * 1000
            ax.scatter(x_mm, V[:, 2] * 1000, s=0.3, c=colour, label=label, rasterized=True)
        ax.axhline(0, color="k", lw=0.8)
        ax.axhspan(0, 3, color="tab:red", alpha=0.12)
        ax.axhline(3, color="tab:red", lw=0.6, ls="--")
        ax.set_ylim(-2, 28)
        ax.set_ylabel("z (mm)")
        ax.set_title(f"spoon {name}", fontsize=9, loc="left")
    axes[0].legend(loc="upper right", fontsize=8, markerscale=12)
    axes[2].set_xlabel("x from the butt (mm)")
    fig.text(0.5, 0.005, NOTE, ha="center", fontsize=7.5)
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig("docs/figures/spoon_profile.png", dpi=130)


if __name__ == "__main__":
    main()
