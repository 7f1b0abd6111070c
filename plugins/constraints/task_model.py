"""Task models from one exemplar: spherical Gaussian mixtures in keypoint frames (Section III-C).

Fitting (:func:`fit_task_model`). The exemplar's good grasp points (the domain expert's
"blue points") are assigned to their nearest skeleton link. At both ends of every link that has
good points, a :class:`~taskgrasp_plugins.constraints.keypoint_frames.KeypointFrame` is built;
the directions from the keypoint to those points are taken in spherical coordinates (θ, φ)
(eq. 6) and one Dirichlet-process ``BayesianGaussianMixture`` is fitted to them.

Scoring (:func:`score_points`). Each cloud point is scored by the mixtures at the two keypoints
of its nearest link, and T_i is their product. A link without good points in the exemplar
scores 0 (the expert marked nothing near it).

Our readings where the paper is silent, all documented in docs/task_models.md:

* **Per link, not per keypoint.** A keypoint on two links (the screwdriver's handle end) has a
  frame for each, since x follows the link; each mixture is fitted to the good points nearest its
  link, so a point is compared with the expert's points in its own part of the skeleton.
* **θ wrap-around.** θ = atan2(y, x) jumps at ±π, where directions pointing back along the link
  lie (the handle seen from the handle end). Each mixture stores a cut angle, the middle of the
  largest gap between the exemplar's θ values, and works in θ' = (θ − cut) mod 2π, so the
  exemplar's points never straddle the seam; a point far from them lies near the seam, where the
  density is negligible anyway.
* **Sign-free eigenvector frames.** Where a frame falls back to the cloud's eigenvectors, the
  signs of y and z are a convention (:mod:`keypoint_frames`), so the mixture lives on the folded
  coordinates (|θ|, min(φ, π − φ)), which a direction shares with its mirror images across the
  frame's y and z planes: its scores do not depend on the sign rule (and there is no seam).
* **Background (ours).** Each keypoint also has a mixture of the directions to the exemplar's
  *other* points near the link; its factor of T_i is the support of the good density times
  the posterior probability of a good direction (:meth:`KeypointMixture.log_score`). On 20
  unseen instances per class (benchmarks/bench_task_models.py) this lifted the share of seeds
  on a dustpan's handle from 4.9 % to 95.7 % and on a cup's handle from 59.6 % to 83.1 %.
  ``background: false`` at fit time gives the paper's model.
* **Normalisation per object.** The densities of a mixture depend on how an instance's
  proportions bend the directions: on a shorter shaft the peak density fell more than tenfold.
  T_i is therefore the product of the keypoint factors divided by its largest value over the
  object's cloud, so the best point of every instance scores 1 and P3 keeps its weight in eq. 2.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.exceptions import ConvergenceWarning

from taskgrasp_core.errors import ConfigError, InputError
from taskgrasp_core.hookspecs import hookimpl
from taskgrasp_core.types import Keypoints3D, SurfaceCloud, TaskScores
from taskgrasp_core.validation import checked
from taskgrasp_plugins.constraints.keypoint_frames import (
    FRAME_EIGEN,
    FRAME_KINDS,
    frame_kind_for,
    link_frame,
    nearest_link,
)

Float = NDArray[np.float64]

MODEL_FORMAT = "taskgrasp-task-model"
MODEL_VERSION = 1
MODELS_DIR = Path(__file__).with_name("models")
# A direction is fully supported where the good density reaches that of the exemplar's good
# points at this quantile (their least typical 5 %).
SUPPORT_QUANTILE = 0.05
TWO_PI = 2.0 * math.pi


# --------------------------------------------------------------------------------------------
# One spherical mixture
# --------------------------------------------------------------------------------------------


def largest_gap_cut(theta: Float) -> float:
    """The middle of the largest gap between the angles ``theta`` on the circle."""
    t = np.sort(np.mod(np.asarray(theta, dtype=np.float64), TWO_PI))
    if len(t) == 0:
        return math.pi
    gaps = np.diff(np.concatenate([t, [t[0] + TWO_PI]]))
    i = int(np.argmax(gaps))
    return float(np.mod(t[i] + gaps[i] / 2.0, TWO_PI))


def unwrap(theta: Float, cut: float) -> Float:
    """θ' = (θ − cut) mod 2π in [0, 2π): the seam moved to the cut."""
    return np.mod(np.asarray(theta, dtype=np.float64) - cut, TWO_PI)


@dataclass(frozen=True)
class SphericalMixture:
    """A Gaussian mixture over (θ', φ) with θ' = (θ − ``theta_cut``) mod 2π.

    Attributes:
        weights: (C,) component weights summing to 1.
        means: (C, 2) component means (θ', φ), radians.
        covariances: (C, 2, 2) full covariances, radians^2.
        theta_cut: the seam of θ' (radians).
        symmetric: evaluate as the mean over the reflections θ → −θ, φ → π − φ.
    """

    weights: Float
    means: Float
    covariances: Float
    theta_cut: float
    symmetric: bool

    def __post_init__(self) -> None:
        c = len(self.weights)
        if c == 0 or self.means.shape != (c, 2) or self.covariances.shape != (c, 2, 2):
            raise InputError(
                f"SphericalMixture: expected weights (C,), means (C, 2), covariances (C, 2, 2); "
                f"got {self.weights.shape}, {self.means.shape}, {self.covariances.shape}"
            )
        if not np.all(np.linalg.eigvalsh(self.covariances) > 0):
            raise InputError("SphericalMixture: covariances must be positive definite")

    def coordinates(self, theta: Float, phi: Float) -> Float:
        """The mixture's (N, 2) coordinates of directions (θ, φ): (θ', φ) with the seam at
        ``theta_cut``, or, for a symmetric mixture, the folded (|θ|, min(φ, π − φ)), which are
        the same for a direction and its mirror images across the frame's y and z planes."""
        theta = np.asarray(theta, dtype=np.float64)
        phi = np.asarray(phi, dtype=np.float64)
        if self.symmetric:
            return np.stack([np.abs(theta), np.minimum(phi, math.pi - phi)], axis=1)
        return np.stack([unwrap(theta, self.theta_cut), phi], axis=1)

    def log_density(self, theta: Float, phi: Float) -> Float:
        """log p(θ, φ) per point, (N,)."""
        X = self.coordinates(theta, phi)
        inv = np.linalg.inv(self.covariances)  # (C, 2, 2)
        _, logdet = np.linalg.slogdet(self.covariances)
        dx = X[:, 0:1] - self.means[None, :, 0]  # (N, C)
        dy = X[:, 1:2] - self.means[None, :, 1]
        # The Mahalanobis form of 2-D components written out: 4x faster than an einsum.
        m = inv[:, 0, 0] * dx * dx + (inv[:, 0, 1] + inv[:, 1, 0]) * dx * dy
        m += inv[:, 1, 1] * dy * dy
        log_c = np.log(self.weights) - math.log(TWO_PI) - 0.5 * logdet  # 2-D normal
        comp = log_c[None, :] - 0.5 * m
        top = comp.max(axis=1)
        return top + np.log(np.exp(comp - top[:, None]).sum(axis=1))

    def to_json(self) -> dict[str, Any]:
        """Plain, JSON-safe parameters."""
        return {
            "weights": self.weights.tolist(),
            "means": self.means.tolist(),
            "covariances": self.covariances.tolist(),
            "theta_cut": self.theta_cut,
            "symmetric": self.symmetric,
        }


def fit_mixture(
    theta: Float,
    phi: Float,
    *,
    symmetric: bool,
    max_components: int,
    concentration: float,
    min_std_rad: float,
    seed: int,
) -> SphericalMixture:
    """Dirichlet-process Gaussian mixture (scikit-learn) over the directions (θ, φ)."""
    from sklearn.mixture import BayesianGaussianMixture
    from threadpoolctl import threadpool_limits

    theta = np.asarray(theta, dtype=np.float64)
    cut = 0.0 if symmetric else largest_gap_cut(theta)
    proto = SphericalMixture(
        np.ones(1), np.zeros((1, 2)), np.eye(2)[None], theta_cut=cut, symmetric=symmetric
    )
    X = proto.coordinates(theta, phi)
    n_comp = max(1, min(max_components, len(X) // 10))
    gmm = BayesianGaussianMixture(
        n_components=n_comp,
        weight_concentration_prior_type="dirichlet_process",
        weight_concentration_prior=concentration,
        covariance_type="full",
        reg_covar=min_std_rad**2,
        max_iter=300,
        random_state=seed,
    )
    # Tiny 2-D problems: BLAS threads only add overhead (10x slower on 2 busy cores).
    with threadpool_limits(limits=1), warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        gmm.fit(X)
    keep = gmm.weights_ > 1e-3  # components the Dirichlet process switched off
    w = gmm.weights_[keep]
    return SphericalMixture(
        weights=w / w.sum(),
        means=np.asarray(gmm.means_[keep], dtype=np.float64),
        covariances=np.asarray(gmm.covariances_[keep], dtype=np.float64),
        theta_cut=cut,
        symmetric=symmetric,
    )


# --------------------------------------------------------------------------------------------
# A task model: mixtures at the ends of the skeleton's links
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class KeypointMixture:
    """The mixtures of one keypoint frame: at ``reference``, x toward ``other``.

    ``mixture`` models the directions to the exemplar's good points near the link (the paper's
    GMM). ``background``, where fitted, models the directions to the other points near the link
    and ``prior_good`` is the share of good points there; the keypoint's score is then the
    posterior probability that a direction is a good one (see :meth:`log_score`).
    """

    reference: str
    other: str
    frame: str
    mixture: SphericalMixture
    n_points: int
    background: SphericalMixture | None = None
    prior_good: float = 1.0
    support_log_density: float = -math.inf

    @property
    def key(self) -> str:
        """``"<reference>-><other>"``, the frame's name in results."""
        return f"{self.reference}->{self.other}"

    def log_score(self, theta: Float, phi: Float) -> Float:
        """log of the keypoint's factor of T_i for directions (θ, φ), at most 0.

        The factor is the *support* of the direction, min(1, p_g / p_s): 1 wherever the
        density of good directions p_g reaches ``support_log_density`` (the density of the 5th
        percentile of the exemplar's own good points), falling off with p_g outside. With a
        background mixture (ours, the default) it is multiplied by the posterior probability of
        a good direction, P(good | θ, φ) = π p_g / (π p_g + (1 − π) p_b). The posterior alone
        is arbitrary where neither mixture has data (a brush's wide block under a
        screwdriver's model), the density alone lets a part beside the good one leak in (a
        dustpan's pan by its handle), and the raw density is a narrow peak that leaves most of
        a good part near 0; the product is near 1 over the good part and near 0 elsewhere.
        """
        lg = self.mixture.log_density(theta, phi)
        support = np.minimum(0.0, lg - self.support_log_density)
        if self.background is None:
            return support
        lb = self.background.log_density(theta, phi)
        a = lg + math.log(self.prior_good)
        return support + a - np.logaddexp(a, lb + math.log1p(-self.prior_good))


@dataclass(frozen=True)
class TaskModelData:
    """A fitted task model for one class and task.

    Attributes:
        class_name: the class it was fitted on.
        task: the task it encodes.
        keypoint_names: the exemplar's keypoint names, in the class's order.
        links: the skeleton's links as name pairs (all of them, with or without mixtures).
        mixtures: two per link that had good points (one at each end).
        exemplar: provenance (``sha256`` of the exemplar, instance, parts, counts).
        fit: the fitting settings.
        software: the taskgrasp version that fitted it.
    """

    class_name: str
    task: str
    keypoint_names: tuple[str, ...]
    links: tuple[tuple[str, str], ...]
    mixtures: tuple[KeypointMixture, ...]
    exemplar: Mapping[str, Any] = field(default_factory=dict)
    fit: Mapping[str, Any] = field(default_factory=dict)
    software: str = ""

    @property
    def name(self) -> str:
        """``"<class>/<task>"``."""
        return f"{self.class_name}/{self.task}"


def software_version() -> str:
    """The installed taskgrasp version."""
    from importlib import metadata

    try:
        return f"taskgrasp {metadata.version('taskgrasp')}"
    except metadata.PackageNotFoundError:
        return "taskgrasp (not installed)"


def fit_task_model(
    exemplar: Any,
    *,
    max_components: int = 8,
    concentration: float = 0.1,
    min_std_rad: float = 0.05,
    max_points: int = 600,
    min_link_share: float = 0.1,
    min_link_points: int = 20,
    background: bool = True,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> TaskModelData:
    """Fit a model to an :class:`~taskgrasp_plugins.constraints.exemplar.Exemplar`.

    ``progress`` receives one line per keypoint mixture.
    """
    names = tuple(exemplar.keypoint_names)
    pos = np.asarray(exemplar.keypoints, dtype=np.float64)
    links = tuple(exemplar.links)
    good = exemplar.points[exemplar.good]
    if len(good) < 5:
        raise InputError(f"exemplar {exemplar.name}: needs at least 5 good points, got {len(good)}")
    owner = nearest_link(good, pos, links)
    rng = np.random.default_rng(seed)
    mixtures = []
    owner_all = nearest_link(exemplar.points, pos, links)
    for li, (a, b) in enumerate(links):
        pts = good[owner == li]
        # A link holding only a sliver of the good points (the handle's front face nearest to
        # the shaft's link) would teach its whole part to be good: it gets no mixtures.
        if len(pts) < max(min_link_points, min_link_share * len(good)):
            continue
        bad = exemplar.points[(owner_all == li) & ~exemplar.good]
        if len(bad) < min_link_points:  # every point near the link is good: compare with the
            bad = exemplar.points[~exemplar.good]  # rest of the object instead
        prior = len(pts) / (len(pts) + len(bad))
        use_bg = background and len(bad) >= min_link_points
        if len(pts) > max_points:
            pts = pts[rng.choice(len(pts), max_points, replace=False)]
        if len(bad) > max_points:
            bad = bad[rng.choice(len(bad), max_points, replace=False)]
        for ref, other in ((a, b), (b, a)):
            kind = frame_kind_for(names, pos, ref, other)
            frame, _ = link_frame(names, pos, ref, other, kind, exemplar.points)
            opts = {
                "symmetric": kind == FRAME_EIGEN,
                "max_components": max_components,
                "concentration": concentration,
                "min_std_rad": min_std_rad,
                "seed": seed,
            }
            theta, phi = frame.spherical(pts)
            mix = fit_mixture(theta, phi, **opts)
            bg = fit_mixture(*frame.spherical(bad), **opts) if use_bg else None
            support = float(np.quantile(mix.log_density(theta, phi), SUPPORT_QUANTILE))
            mixtures.append(
                KeypointMixture(
                    names[ref],
                    names[other],
                    kind,
                    mix,
                    len(pts),
                    bg,
                    prior if use_bg else 1.0,
                    support,
                )
            )
            if progress is not None:
                extra = f", background {len(bg.weights)} components" if bg is not None else ""
                progress(
                    f"  {names[ref]:>14s} (link to {names[other]}): {len(pts)} good points, "
                    f"{kind} frame, {len(mix.weights)} components{extra}"
                )
    if not mixtures:
        raise InputError(
            f"exemplar {exemplar.name}: no link has {min_link_points} or more good points "
            f"(and {100 * min_link_share:.0f} % of them) near it"
        )
    return TaskModelData(
        class_name=exemplar.class_name,
        task=exemplar.task,
        keypoint_names=names,
        links=tuple((names[a], names[b]) for a, b in links),
        mixtures=tuple(mixtures),
        exemplar={
            "sha256": exemplar.sha256(),
            "name": exemplar.name,
            "parts": list(exemplar.parts),
            "source": dict(exemplar.source),
            "n_points": int(len(exemplar.points)),
            "n_good": int(exemplar.good.sum()),
        },
        fit={
            "max_components": max_components,
            "concentration": concentration,
            "min_std_rad": min_std_rad,
            "max_points": max_points,
            "min_link_share": min_link_share,
            "min_link_points": min_link_points,
            "background": background,
            "seed": seed,
        },
        software=software_version(),
    )


def score_points(
    model: TaskModelData, points: Float, keypoints: Keypoints3D, normalise: bool = True
) -> TaskScores:
    """T_i for ``points`` (N, 3) on an object with skeleton ``keypoints``.

    Keypoints are matched to the model's by name (so a screwdriver model scores a brush through
    its handle_start and handle_end). Links with a missing end are skipped and recorded; with no
    usable link at all every point scores 1 (the task model cannot tell, and says so).
    """
    P = np.asarray(points, dtype=np.float64)
    have = {n: i for i, n in enumerate(keypoints.names)}
    pos = keypoints.positions_world
    notes: list[str] = [f"keypoint {n} missing: {why}" for n, why in keypoints.missing.items()]
    usable: list[tuple[str, str]] = []
    for a, b in model.links:
        if a in have and b in have:
            if np.linalg.norm(pos[have[a]] - pos[have[b]]) < 0.005:
                notes.append(f"link {a}-{b} skipped: its keypoints coincide")
            else:
                usable.append((a, b))
        else:
            gone = [n for n in (a, b) if n not in have]
            notes.append(f"link {a}-{b} skipped: keypoint {', '.join(gone)} not in the skeleton")
    if not usable:
        notes.append("no usable link: every point scores 1 (seeds are uniform)")
        return TaskScores(np.ones(len(P)), model.name, {}, tuple(notes), _source(model))
    if len(P) == 0:
        return TaskScores(np.zeros(0), model.name, {}, tuple(notes), _source(model))
    by_link: dict[tuple[str, str], list[KeypointMixture]] = {}
    for km in model.mixtures:
        key = (km.reference, km.other) if (km.reference, km.other) in usable else None
        key = key or ((km.other, km.reference) if (km.other, km.reference) in usable else None)
        if key is not None:
            by_link.setdefault(key, []).append(km)
    idx_links = [(have[a], have[b]) for a, b in usable]
    owner = nearest_link(P, pos, idx_links)
    log_t = np.full(len(P), -np.inf)
    frames: dict[str, str] = {}
    names = keypoints.names
    for li, link in enumerate(usable):
        sel = np.flatnonzero(owner == li)
        mixes = by_link.get(link, [])
        if len(sel) == 0 or not mixes:
            continue
        acc = np.zeros(len(sel))
        for km in mixes:
            frame, note = link_frame(names, pos, have[km.reference], have[km.other], km.frame, P)
            frames[km.key] = frame.kind
            if note is not None:
                notes.append(note + " (the model was fitted with a third keypoint)")
            theta, phi = frame.spherical(P[sel])
            acc += km.log_score(theta, phi)  # T_i: product over the link's keypoints
        log_t[sel] = acc
    finite = np.isfinite(log_t)
    values = np.zeros(len(P))
    if finite.any():
        if normalise:  # per object: the best point scores 1
            values[finite] = np.exp(log_t[finite] - log_t[finite].max())
        else:
            values[finite] = np.minimum(np.exp(log_t[finite]), 1.0)
    else:
        notes.append("no point lies nearest to a link the model has mixtures for")
    return TaskScores(values, model.name, frames, tuple(dict.fromkeys(notes)), _source(model))


def _source(model: TaskModelData) -> dict[str, Any]:
    """The exemplar's source (object, instance, seed, ...) as the model records it."""
    src = model.exemplar.get("source") if isinstance(model.exemplar, Mapping) else None
    return dict(src) if isinstance(src, Mapping) else {}


# --------------------------------------------------------------------------------------------
# Model files: versioned JSON, no pickle
# --------------------------------------------------------------------------------------------


def model_to_json(model: TaskModelData) -> dict[str, Any]:
    """The JSON document of a model file."""
    return {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "class": model.class_name,
        "task": model.task,
        "keypoint_names": list(model.keypoint_names),
        "links": [list(link) for link in model.links],
        "software": model.software,
        "exemplar": dict(model.exemplar),
        "fit": dict(model.fit),
        "mixtures": [
            {
                "reference": km.reference,
                "other": km.other,
                "frame": km.frame,
                "n_points": km.n_points,
                **km.mixture.to_json(),
                "background": None if km.background is None else km.background.to_json(),
                "prior_good": km.prior_good,
                "support_log_density": km.support_log_density,
            }
            for km in model.mixtures
        ],
    }


def save_model(model: TaskModelData, path: str | Path) -> Path:
    """Write ``model`` to ``path`` (JSON) through a temporary file and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(model_to_json(model), indent=1, allow_nan=False)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text + "\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _field(doc: Mapping[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in doc:
        raise ConfigError(f"{where}: missing field {key!r}")
    value = doc[key]
    if not isinstance(value, kind):
        raise ConfigError(f"{where}: field {key!r} must be {kind}, got {type(value).__name__}")
    return value


def _mixture(m: Any, w: str) -> SphericalMixture:
    if not isinstance(m, dict):
        raise ConfigError(f"{w}: expected an object")
    try:
        mix = SphericalMixture(
            weights=np.asarray(_field(m, "weights", list, w), dtype=np.float64),
            means=np.asarray(_field(m, "means", list, w), dtype=np.float64),
            covariances=np.asarray(_field(m, "covariances", list, w), dtype=np.float64),
            theta_cut=float(_field(m, "theta_cut", (int, float), w)),
            symmetric=bool(_field(m, "symmetric", bool, w)),
        )
    except (InputError, ValueError, TypeError, np.linalg.LinAlgError) as exc:
        raise ConfigError(f"{w}: {exc}") from exc
    if not (np.all(np.isfinite(mix.means)) and abs(mix.weights.sum() - 1.0) < 1e-6):
        raise ConfigError(f"{w}: weights must sum to 1 and means be finite")
    if np.any(mix.weights <= 0):
        raise ConfigError(f"{w}: weights must be positive")
    return mix


def model_from_json(doc: Any, where: str) -> TaskModelData:
    """Parse and validate a model document; every error names ``where`` and the field."""
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: expected a JSON object, got {type(doc).__name__}")
    fmt = doc.get("format")
    if fmt != MODEL_FORMAT:
        raise ConfigError(
            f"{where}: not a task model file (format {fmt!r}, expected {MODEL_FORMAT!r})"
        )
    version = doc.get("version")
    if version != MODEL_VERSION:
        raise ConfigError(
            f"{where}: task model version {version!r}, this taskgrasp reads version "
            f"{MODEL_VERSION}; refit it with taskgrasp-fit"
        )
    names = tuple(str(n) for n in _field(doc, "keypoint_names", list, where))
    links = []
    for i, link in enumerate(_field(doc, "links", list, where)):
        if not (isinstance(link, list) and len(link) == 2 and all(n in names for n in link)):
            raise ConfigError(f"{where}: links[{i}] must be two of {list(names)}, got {link!r}")
        links.append((str(link[0]), str(link[1])))
    mixtures = []
    for i, m in enumerate(_field(doc, "mixtures", list, where)):
        w = f"{where}: mixtures[{i}]"
        if not isinstance(m, dict):
            raise ConfigError(f"{w}: expected an object")
        ref, other = str(_field(m, "reference", str, w)), str(_field(m, "other", str, w))
        if (ref, other) not in links and (other, ref) not in links:
            raise ConfigError(f"{w}: ({ref}, {other}) is not a link of the model")
        frame = _field(m, "frame", str, w)
        if frame not in FRAME_KINDS:
            raise ConfigError(f"{w}: frame must be one of {FRAME_KINDS}, got {frame!r}")
        mix = _mixture(m, w)
        bg = None if m.get("background") is None else _mixture(m["background"], f"{w}.background")
        prior = float(_field(m, "prior_good", (int, float), w))
        if not 0.0 < prior <= 1.0 or (bg is not None and prior >= 1.0):
            raise ConfigError(f"{w}: prior_good must lie in (0, 1) with a background, got {prior}")
        n = int(m.get("n_points", 0))
        support = float(_field(m, "support_log_density", (int, float), w))
        if not math.isfinite(support):
            raise ConfigError(f"{w}: support_log_density must be finite, got {support}")
        mixtures.append(KeypointMixture(ref, other, frame, mix, n, bg, prior, support))
    if not mixtures:
        raise ConfigError(f"{where}: the model has no mixtures")
    return TaskModelData(
        class_name=str(_field(doc, "class", str, where)),
        task=str(_field(doc, "task", str, where)),
        keypoint_names=names,
        links=tuple(links),
        mixtures=tuple(mixtures),
        exemplar=dict(doc.get("exemplar") or {}),
        fit=dict(doc.get("fit") or {}),
        software=str(doc.get("software", "")),
    )


def load_model(path: str | Path) -> TaskModelData:
    """Read a model file; a missing, corrupt, truncated or wrong-version file raises
    :class:`ConfigError` naming the file and what is wrong."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"task model file {path}: does not exist")
    try:
        doc = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(
            f"task model file {path}: not valid JSON (corrupt or truncated): {exc}"
        ) from exc
    return model_from_json(doc, f"task model file {path}")


def shipped_models(models_dir: Path = MODELS_DIR) -> dict[str, Path]:
    """``"<class>/<task>" -> path`` of the model files in ``models_dir``."""
    out = {}
    for p in sorted(models_dir.glob("*.json")):
        cls, _, task = p.stem.partition("__")
        if task:
            out[f"{cls}/{task}"] = p
    return out


def model_path(name: str, models_dir: Path = MODELS_DIR) -> Path:
    """File name of the shipped model ``"<class>/<task>"``."""
    cls, _, task = name.partition("/")
    return models_dir / f"{cls}__{task}.json"


# --------------------------------------------------------------------------------------------
# The provider and P3
# --------------------------------------------------------------------------------------------


class SphericalGmmTaskModels:
    """The paper's task models, as the ``spherical_gmm`` task model provider.

    Args:
        model: None (default) for the model of the trial's class and task; ``"<class>/<task>"``
            for another shipped model (e.g. ``screwdriver/tool_use`` on a brush: keypoints are
            matched by name, so the brush's handle_start and handle_end take the screwdriver's);
            or the path of a model file.
        models_dir: folder of ``<class>__<task>.json`` model files (default: the shipped ones).
        normalise: divide T_i by its largest value on the object (see the module docs); False
            keeps the raw product, clipped to 1.
        model_map: ``"<class>/<task>" -> model name`` for pairs scored by another model (Table
            I scores brush and dustpan tool use with ``screwdriver/tool_use``); ``model``, when
            set, overrides it.

    A cup's ``tool_use`` is pouring: with no ``<class>/tool_use`` model and a
    ``<class>/pour`` one, the pour model is used (Table I puts it in the tool-use column).
    """

    @checked("constraints.task_model")
    def __init__(
        self,
        *,
        model: str | None = None,
        models_dir: str | None = None,
        normalise: bool = True,
        model_map: Mapping[str, str] | None = None,
    ) -> None:
        self.model = model
        self.model_map = dict(model_map or {})
        for key, value in self.model_map.items():
            if key.count("/") != 1 or not isinstance(value, str):
                raise ConfigError(
                    f"constraints.task_model.model_map: keys are '<class>/<task>' and values "
                    f"model names, got {key!r}: {value!r}"
                )
        self.models_dir = MODELS_DIR if models_dir is None else Path(models_dir)
        if not self.models_dir.is_dir():
            raise ConfigError(
                f"constraints.task_model.models_dir: {self.models_dir} is not a folder"
            )
        self.normalise = normalise
        self._available = shipped_models(self.models_dir)  # read once, not per trial
        self._cache: dict[str, TaskModelData] = {}

    def resolve(self, object_class: str, task: str) -> TaskModelData:
        """The model that scores ``task`` on ``object_class``."""
        available = self._available
        if self.model is not None and (self.model.endswith(".json") or "/" not in self.model):
            return self._load(self.model, Path(self.model))
        name = (
            self.model or self.model_map.get(f"{object_class}/{task}") or f"{object_class}/{task}"
        )
        if name not in available and self.model is None and task == "tool_use":
            pour = f"{object_class}/pour"
            name = pour if pour in available else name
        if name not in available:
            key = "constraints.model" if self.model else "task"
            raise ConfigError(
                f"{key}: no task model {name!r}; available: {sorted(available)} (fit one with "
                "taskgrasp-fit, or set constraints.model)"
            )
        return self._load(name, available[name])

    def _load(self, key: str, path: Path) -> TaskModelData:
        if key not in self._cache:
            self._cache[key] = load_model(path)
        return self._cache[key]

    def point_scores(
        self, cloud: SurfaceCloud, keypoints: Keypoints3D, object_class: str, task: str
    ) -> TaskScores:
        """T_i of the resolved model for every cloud point."""
        model = self.resolve(object_class, task)
        shared = set(model.keypoint_names) & (set(keypoints.names) | set(keypoints.missing))
        if not shared:
            raise ConfigError(
                f"task model {model.name}: its keypoints {list(model.keypoint_names)} do not "
                f"match the {object_class} skeleton's {list(keypoints.names)}"
            )
        return score_points(model, cloud.points_world, keypoints, self.normalise)


class TaskCriterion:
    """P3 (eq. 5): how well the contacts lie where the task model wants fingertips.

    With one constraint per class and task (as in the paper), P3 = T for the grasp, taken as the
    geometric mean of T_i at the cloud points nearest to the k contacts: one contact on a
    forbidden part (T = 0) makes P3 = 0, and the value stays comparable across hands with
    different k. None when the trial has no task scores.
    """

    paper_symbol = "P3"
    needs_point_scores = True

    def __call__(self, grasp: Any, context: Any) -> float | None:
        scores = context.point_scores
        if scores is None or len(grasp.contacts_world) == 0:
            return None
        t = np.clip(scores[context.nearest(grasp.contacts_world)], 0.0, 1.0)
        if np.any(t <= 0.0):
            return 0.0
        return float(np.exp(np.mean(np.log(t))))  # eq. 5 with the per-contact T_i


@hookimpl
def taskgrasp_register_task_models() -> dict[str, type]:
    """The paper's spherical-GMM task models, as ``constraints.task_model.name: spherical_gmm``."""
    return {"spherical_gmm": SphericalGmmTaskModels}


@hookimpl
def taskgrasp_register_criteria() -> dict[str, type]:
    """P3 (eq. 5), as the criterion ``task``."""
    return {"task": TaskCriterion}
