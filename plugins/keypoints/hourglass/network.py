"""The stacked hourglass network (Newell, Yang and Deng 2016) and its sub-pixel peak read-out.

Shapes: the input is a batch of object crops ``(B, C_in, S, S)`` float32 (``S`` =
``input_px``; channels RGB in [0, 1], the object mask in {0, 1} and the depth relative to the
crop's median object depth, see :mod:`.crop`); every stack outputs heatmaps
``(B, n_channels, R, R)`` with ``R`` = ``heatmap_px`` = ``S / 2**stem_downsample``. One network
serves all classes: each class owns its own block of heatmap channels (the class's keypoints in
schema order), chosen by :attr:`channel_slices` at read-out, so classes never compete for a
channel and adding a class only adds channels.

Example::

    >>> net = StackedHourglass(n_channels=16, n_stacks=2, n_features=32, input_px=64,
    ...                        heatmap_px=16)
    >>> [h.shape for h in net(torch.zeros(1, 5, 64, 64))]
    [torch.Size([1, 16, 16, 16]), torch.Size([1, 16, 16, 16])]
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as nnf

from taskgrasp_core.errors import ConfigError


class Residual(nn.Module):
    """Newell's bottleneck residual module: BN-ReLU-1x1, BN-ReLU-3x3, BN-ReLU-1x1, plus skip."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        mid = max(c_out // 2, 1)
        self.body = nn.Sequential(
            nn.BatchNorm2d(c_in),
            nn.ReLU(inplace=True),
            nn.Conv2d(c_in, mid, 1),
            nn.BatchNorm2d(mid),
            nn.ReLU(inplace=True),
            nn.Conv2d(mid, mid, 3, padding=1),
            nn.BatchNorm2d(mid),
            nn.ReLU(inplace=True),
            nn.Conv2d(mid, c_out, 1),
        )
        self.skip = nn.Identity() if c_in == c_out else nn.Conv2d(c_in, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x) + self.skip(x)


class Hourglass(nn.Module):
    """One hourglass of ``depth`` levels: pool, recurse, upsample, add the skip branch."""

    def __init__(self, depth: int, n_features: int) -> None:
        super().__init__()
        self.skip = Residual(n_features, n_features)
        self.down = Residual(n_features, n_features)
        self.inner = (
            Hourglass(depth - 1, n_features) if depth > 1 else Residual(n_features, n_features)
        )
        self.up = Residual(n_features, n_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        low = self.up(self.inner(self.down(nnf.max_pool2d(x, 2))))
        return self.skip(x) + nnf.interpolate(low, scale_factor=2.0, mode="nearest")


class StackedHourglass(nn.Module):
    """Stacks of hourglasses with intermediate supervision (every stack predicts heatmaps,
    which are mapped back into the feature stream for the next stack, as in Newell 2016).

    Args:
        n_channels: heatmap channels (the sum of the keypoint counts of all classes).
        n_stacks: number of hourglasses; the loss supervises the output of each.
        n_features: feature width inside the hourglasses.
        input_px: side of the square input crop.
        heatmap_px: side of the output heatmaps; ``input_px / heatmap_px`` must be a power of
            two (the stem downsamples by strided convolution and pooling).
        in_channels: input channels (5: RGB, mask, relative depth).
        depth: levels of each hourglass; ``heatmap_px`` must be divisible by ``2**depth``.
    """

    def __init__(
        self,
        *,
        n_channels: int,
        n_stacks: int = 2,
        n_features: int = 64,
        input_px: int = 128,
        heatmap_px: int = 32,
        in_channels: int = 5,
        depth: int = 3,
    ) -> None:
        super().__init__()
        ratio = input_px / heatmap_px
        down = round(math.log2(ratio)) if ratio >= 1 else -1
        if down < 0 or 2**down != ratio:
            raise ConfigError(
                f"keypoints.input_px / keypoints.heatmap_px must be a power of two, got "
                f"{input_px} / {heatmap_px}"
            )
        if heatmap_px % (2**depth):
            raise ConfigError(
                f"keypoints.heatmap_px ({heatmap_px}) must be divisible by 2**depth ({2**depth})"
            )
        if n_stacks < 1 or n_features < 4:
            raise ConfigError(
                f"keypoints.n_stacks >= 1 and keypoints.n_features >= 4 expected, got "
                f"{n_stacks}, {n_features}"
            )
        self.n_stacks = n_stacks
        stem: list[nn.Module] = []
        c = in_channels
        for i in range(down):
            # The first halving is a strided 7x7 convolution (Newell's stem), the rest pooling.
            if i == 0:
                stem += [
                    nn.Conv2d(c, n_features // 2, 7, stride=2, padding=3),
                    nn.BatchNorm2d(n_features // 2),
                    nn.ReLU(inplace=True),
                    Residual(n_features // 2, n_features),
                ]
                c = n_features
            else:
                stem += [nn.MaxPool2d(2), Residual(c, n_features)]
        if down == 0:
            stem += [nn.Conv2d(c, n_features, 3, padding=1)]
        self.stem = nn.Sequential(*stem)
        self.hourglasses = nn.ModuleList(Hourglass(depth, n_features) for _ in range(n_stacks))
        self.features = nn.ModuleList(
            nn.Sequential(
                Residual(n_features, n_features),
                nn.Conv2d(n_features, n_features, 1),
                nn.BatchNorm2d(n_features),
                nn.ReLU(inplace=True),
            )
            for _ in range(n_stacks)
        )
        self.heads = nn.ModuleList(nn.Conv2d(n_features, n_channels, 1) for _ in range(n_stacks))
        self.merge_features = nn.ModuleList(
            nn.Conv2d(n_features, n_features, 1) for _ in range(n_stacks - 1)
        )
        self.merge_heatmaps = nn.ModuleList(
            nn.Conv2d(n_channels, n_features, 1) for _ in range(n_stacks - 1)
        )

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Heatmaps of every stack, ``n_stacks`` tensors of shape (B, n_channels, R, R)."""
        x = self.stem(x)
        out = []
        for i in range(self.n_stacks):
            f = self.features[i](self.hourglasses[i](x))
            h = self.heads[i](f)
            out.append(h)
            if i < self.n_stacks - 1:
                x = x + self.merge_features[i](f) + self.merge_heatmaps[i](h)
        return out


def soft_argmax_peaks(heatmaps: torch.Tensor, radius: int = 2) -> tuple[torch.Tensor, torch.Tensor]:
    """Sub-pixel peak and confidence of each heatmap.

    The integer maximum is refined by a soft-argmax over the ``(2 radius + 1)^2`` window around
    it (weights: the heatmap clipped at 0), which is unbiased for a symmetric peak and ignores
    distant secondary modes. Coordinates are heatmap pixel centres (x right, y down).

    Args:
        heatmaps: (..., R, R) float tensor.
        radius: half-size of the refinement window, heatmap pixels.

    Returns:
        xy: (..., 2) float tensor, heatmap pixels; confidence: (...,) the peak value, clipped
        to [0, 1] (the training target's peak is 1 for a visible keypoint).
    """
    *lead, h, w = heatmaps.shape
    flat = heatmaps.reshape(-1, h, w)
    n = flat.shape[0]
    idx = flat.reshape(n, -1).argmax(dim=1)
    py, px = idx // w, idx % w
    offs = torch.arange(-radius, radius + 1, device=heatmaps.device)
    ys = (py[:, None] + offs[None, :]).clamp(0, h - 1)  # (n, 2r+1)
    xs = (px[:, None] + offs[None, :]).clamp(0, w - 1)
    win = flat[torch.arange(n)[:, None, None], ys[:, :, None], xs[:, None, :]].clamp(min=0)
    valid_y = (py[:, None] + offs[None, :] >= 0) & (py[:, None] + offs[None, :] < h)
    valid_x = (px[:, None] + offs[None, :] >= 0) & (px[:, None] + offs[None, :] < w)
    win = win * (valid_y[:, :, None] & valid_x[:, None, :])
    total = win.sum(dim=(1, 2)).clamp(min=1e-12)
    y = (win.sum(dim=2) * ys).sum(dim=1) / total
    x = (win.sum(dim=1) * xs).sum(dim=1) / total
    peak = flat.reshape(n, -1).max(dim=1).values.clamp(0.0, 1.0)
    xy = torch.stack([x, y], dim=-1).reshape(*lead, 2)
    return xy, peak.reshape(*lead)


def gaussian_heatmaps(
    xy: torch.Tensor, amplitude: torch.Tensor, size_px: int, sigma_px: float
) -> torch.Tensor:
    """Training targets: an isotropic Gaussian of peak ``amplitude`` at each ``xy``.

    Args:
        xy: (B, K, 2) keypoint positions, heatmap pixels.
        amplitude: (B, K) peak heights (0 gives an empty map).
        size_px: heatmap side ``R``.
        sigma_px: standard deviation, heatmap pixels.

    Returns:
        (B, K, R, R) float tensor.
    """
    g = torch.arange(size_px, dtype=xy.dtype, device=xy.device)
    dx = (g[None, None, :] - xy[..., 0:1]) ** 2  # (B, K, R)
    dy = (g[None, None, :] - xy[..., 1:2]) ** 2
    e = torch.exp(-(dy[..., :, None] + dx[..., None, :]) / (2.0 * sigma_px**2))
    return e * amplitude[..., None, None]
