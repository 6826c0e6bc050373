"""Camera encoder in plain torch: a small ResNet and a spatial-softmax keypoint head, optionally
conditioned on the task (FiLM, as RT-1's FiLM-EfficientNet: each stage's output scaled and shifted
per channel by a projection of the instruction, so the map can pick out the object it names).

Module names follow the usual ResNet layout (conv1, bn1, layer1.0.conv1, ..., downsample.0), so
with channels [64, 128, 256, 512], blocks 2, norm batch and maxpool true, ResNet-18 weights
converted to a local .safetensors file load unchanged (`VisionConfig.pretrained`).
"""

from __future__ import annotations

from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from robo.errors import RoboError
from robo.policy.config import VisionConfig


class FrozenBatchNorm2d(nn.Module):
    """Batch norm with fixed statistics and affine, all buffers: ACT's and DETR's choice over
    pretrained ResNet weights (LeRobot's ACT too). From random weights it is the identity."""

    def __init__(self, channels: int, eps: float = 1e-5):
        super().__init__()
        self.eps = eps
        for name, fill in (("weight", 1.0), ("bias", 0.0), ("running_mean", 0.0), ("running_var", 1.0)):
            self.register_buffer(name, torch.full((channels,), fill))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        scale = self.weight * (self.running_var + self.eps).rsqrt()
        shift = self.bias - self.running_mean * scale
        return x * scale[None, :, None, None] + shift[None, :, None, None]


def _norm(kind: str, channels: int) -> nn.Module:
    if kind == "batch":
        return nn.BatchNorm2d(channels)
    if kind == "frozen":
        return FrozenBatchNorm2d(channels)
    if kind == "group":
        # GroupNorm: batch statistics would couple samples and behave differently in eval mode
        return nn.GroupNorm(max(1, channels // 16), channels)
    raise RoboError(f"policy.vision.norm: unknown '{kind}' (use group, batch or frozen)")


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int, norm: str):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = _norm(norm, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = _norm(norm, cout)
        self.downsample = None
        if stride != 1 or cin != cout:
            self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), _norm(norm, cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        skip = x if self.downsample is None else self.downsample(x)
        return F.relu(out + skip)


class ResNetBackbone(nn.Module):
    """Stem (7x7 stride 2) then one stage per entry of `channels`; stride 2 from stage 2 on."""

    def __init__(self, cfg: VisionConfig, in_channels: int = 3):
        super().__init__()
        if not cfg.channels:
            raise RoboError("policy.vision.channels must list at least one stage width")
        c0 = cfg.channels[0]
        self.conv1 = nn.Conv2d(in_channels, c0, 7, 2, 3, bias=False)
        self.bn1 = _norm(cfg.norm, c0)
        self.maxpool = nn.MaxPool2d(3, 2, 1) if cfg.maxpool else nn.Identity()
        cin = c0
        for i, cout in enumerate(cfg.channels):
            blocks = [BasicBlock(cin if j == 0 else cout, cout, 2 if (i > 0 and j == 0) else 1, cfg.norm)
                      for j in range(cfg.blocks)]
            setattr(self, f"layer{i + 1}", nn.Sequential(*blocks))
            cin = cout
        self.n_stages = len(cfg.channels)
        self.out_channels = cin

    def forward(self, x: torch.Tensor, film: list[tuple[torch.Tensor, torch.Tensor]] | None = None) -> torch.Tensor:
        """film: per stage, (N, C) scale and shift offsets; the stage output becomes x (1 + scale) + shift."""
        x = self.maxpool(F.relu(self.bn1(self.conv1(x))))
        for i in range(self.n_stages):
            x = getattr(self, f"layer{i + 1}")(x)
            if film is not None:
                scale, shift = film[i]
                x = x * (1 + scale[:, :, None, None]) + shift[:, :, None, None]
        return x


class SpatialSoftmax(nn.Module):
    """Feature map -> K keypoints: a 1x1 conv, a softmax over pixels, the expected (x, y)."""

    def __init__(self, channels: int, height: int, width: int, keypoints: int):
        super().__init__()
        self.proj = nn.Conv2d(channels, keypoints, 1)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, height), torch.linspace(-1, 1, width), indexing="ij")
        self.register_buffer("grid", torch.stack([xs.reshape(-1), ys.reshape(-1)], -1), persistent=False)
        self.keypoints = keypoints

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        logits = self.proj(x).flatten(2)  # (N, K, HW)
        attention = logits.softmax(-1)
        return (attention @ self.grid).flatten(1)  # (N, 2K)


class ImageEncoder(nn.Module):
    """(N, 3, H, W) in normalised pixel units -> (N, feature_dim); `feature_map` for token models."""

    def __init__(self, cfg: VisionConfig, image_shape: tuple[int, int, int], film_dim: int = 0):
        super().__init__()
        self.cfg = cfg
        c, h, w = image_shape
        self.crop = tuple(cfg.crop) if cfg.crop else None
        if self.crop and (self.crop[0] > h or self.crop[1] > w):
            raise RoboError(f"policy.vision.crop {list(self.crop)} is larger than the images ({h}x{w})")
        self.backbone = ResNetBackbone(cfg, c)
        ih, iw = self.crop or (h, w)
        with torch.no_grad():
            fh, fw = self.backbone(torch.zeros(1, c, ih, iw)).shape[-2:]
        self.map_shape = (self.backbone.out_channels, int(fh), int(fw))
        self.pool = SpatialSoftmax(self.backbone.out_channels, int(fh), int(fw), cfg.keypoints)
        self.out = nn.Linear(2 * cfg.keypoints, cfg.feature_dim)
        self.feature_dim = cfg.feature_dim
        self.film = None
        if film_dim:  # zero-initialised: training starts from the unconditioned encoder
            self.film = nn.Linear(film_dim, 2 * sum(cfg.channels))
            nn.init.zeros_(self.film.weight)
            nn.init.zeros_(self.film.bias)

    def crop_images(self, x: torch.Tensor) -> torch.Tensor:
        if self.crop is None:
            return x
        ch, cw = self.crop
        h, w = x.shape[-2:]
        if not self.training:
            top, left = (h - ch) // 2, (w - cw) // 2
            return x[..., top:top + ch, left:left + cw]
        # a random crop per image: cheap augmentation the Diffusion Policy paper relies on
        n = x.shape[0]
        top = torch.randint(0, h - ch + 1, (n,), device=x.device)
        left = torch.randint(0, w - cw + 1, (n,), device=x.device)
        rows = (top[:, None] + torch.arange(ch, device=x.device))[:, None, :, None].expand(n, x.shape[1], ch, w)
        x = x.gather(2, rows)
        cols = (left[:, None] + torch.arange(cw, device=x.device))[:, None, None, :].expand(n, x.shape[1], ch, cw)
        return x.gather(3, cols)

    def _film(self, cond: torch.Tensor | None) -> list[tuple[torch.Tensor, torch.Tensor]] | None:
        if self.film is None:
            return None
        if cond is None:
            raise RoboError("policy.film: the camera encoder is conditioned on the task, and none was given")
        out, i = [], 0
        params = self.film(cond)
        for c in self.cfg.channels:
            out.append((params[:, i:i + c], params[:, i + c:i + 2 * c]))
            i += 2 * c
        return out

    def feature_map(self, x: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        """(N, C, h, w); cond: (N, film_dim) task features when the encoder has FiLM layers."""
        return self.backbone(self.crop_images(x), self._film(cond))

    def keypoints(self, fmap: torch.Tensor) -> torch.Tensor:
        """A feature map -> (N, feature_dim): spatial-softmax keypoints through the output layer."""
        return F.relu(self.out(self.pool(fmap)))

    def forward(self, x: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        return self.keypoints(self.feature_map(x, cond))

    def load_pretrained(self, path: str | Path) -> int:
        """Load backbone weights from a local .safetensors file; returns the number of tensors set."""
        from safetensors.torch import load_file

        path = Path(path)
        if not path.is_file():
            raise RoboError(f"policy.vision.pretrained: no file {path} (a local .safetensors file)")
        weights = load_file(str(path))
        own = self.backbone.state_dict()
        loaded = {}
        for key, value in weights.items():
            for prefix in ("", "backbone.", "model.", "encoder."):
                if key.startswith(prefix) and key[len(prefix):] in own:
                    name = key[len(prefix):]
                    if own[name].shape != value.shape:
                        raise RoboError(
                            f"{path}: {key} has shape {list(value.shape)}, the encoder expects "
                            f"{list(own[name].shape)}: match policy.vision.channels/blocks/norm"
                        )
                    loaded[name] = value
                    break
        if not loaded:
            raise RoboError(f"{path}: no tensor matches the encoder (expected names like conv1.weight)")
        self.backbone.load_state_dict(loaded, strict=False)
        return len(loaded)
