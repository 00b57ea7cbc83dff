"""The point-cloud encoder: farthest-point patches -> shared PointNet + centre embedding -> transformer.

Point-BERT-shaped and CPU-sized. It reads an object's points normalised to the unit sphere
(`pointcloud.ObjectCloud.normalised`) and returns one feature token per patch. It can start from
weights pre-trained on the procedural object library (`llm_frontend.pretrain`): `save_encoder`
and `load_encoder` keep such weights with their config in one safetensors file.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file
from torch import nn

CONFIG_KEY = "point_encoder_config"


@dataclass(frozen=True)
class PointEncoderConfig:
    """Schema of the point-cloud encoder (small CPU-friendly defaults; the paper uses 512x384).

    Attributes:
        num_groups: G, patches sampled by farthest-point sampling = feature tokens per object.
        group_size: K, nearest neighbours per patch (the patch's centre is one of them).
        width: C, feature size of every token.
        depth: transformer encoder layers over the G patch tokens.
        heads: attention heads per layer (must divide `width`).
    """

    num_groups: int = 64
    group_size: int = 32
    width: int = 256
    depth: int = 2
    heads: int = 4

    def __post_init__(self):
        for name in ("num_groups", "group_size", "width", "depth", "heads"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"PointEncoderConfig.{name} must be a positive integer, got {value!r}")
        if self.width % self.heads:
            raise ValueError(f"width ({self.width}) must be divisible by heads ({self.heads})")


def check_points(points: torch.Tensor, min_points: int) -> None:
    """Raise ValueError unless `points` is a finite float tensor (B, N, 3) with N >= `min_points`."""
    if not isinstance(points, torch.Tensor) or not points.is_floating_point():
        raise ValueError(f"points must be a float tensor (B, N, 3), got {type(points).__name__}"
                         f"{'' if not isinstance(points, torch.Tensor) else ' of ' + str(points.dtype)}")
    if points.ndim != 3 or points.shape[-1] != 3 or points.shape[0] < 1:
        raise ValueError(f"points must have shape (B, N, 3), got {tuple(points.shape)}")
    if points.shape[1] < min_points:
        raise ValueError(f"the encoder needs at least {min_points} points per cloud, got N={points.shape[1]}")
    if not torch.isfinite(points).all():
        raise ValueError("points contain NaN or infinite coordinates")


def farthest_point_sample(points: torch.Tensor, num_samples: int) -> torch.Tensor:
    """Deterministic farthest-point sampling starting from point 0 of every cloud.

    Args:
        points: (B, N, 3) coordinates.
        num_samples: S <= N centres to pick.

    Returns:
        (B, S) long indices into N; ties go to the lowest index (torch.argmax picks the first).
    """
    batch, count, _ = points.shape
    rows = torch.arange(batch, device=points.device)
    chosen = torch.zeros(batch, num_samples, dtype=torch.long, device=points.device)
    nearest = torch.full((batch, count), float("inf"), dtype=points.dtype, device=points.device)
    current = torch.zeros(batch, dtype=torch.long, device=points.device)
    for step in range(num_samples):
        chosen[:, step] = current
        centre = points[rows, current]  # (B, 3)
        nearest = torch.minimum(nearest, ((points - centre[:, None]) ** 2).sum(-1))  # (B, N)
        current = nearest.argmax(dim=1)
    return chosen


def group_neighbours(points: torch.Tensor, centres: torch.Tensor, group_size: int) -> torch.Tensor:
    """The `group_size` nearest points of every centre, relative to it.

    Args:
        points: (B, N, 3) coordinates.
        centres: (B, S, 3) coordinates (usually a subset of `points`).
        group_size: K <= N.

    Returns:
        (B, S, K, 3) neighbour coordinates minus their centre (order within a group is irrelevant:
        the patch network max-pools over it).
    """
    # Explicit differences, not torch.cdist: its matmul path is not exact, which would let the
    # neighbour sets depend on point order.
    squared = ((centres[:, :, None, :] - points[:, None, :, :]) ** 2).sum(-1)  # (B, S, N)
    index = squared.topk(group_size, dim=-1, largest=False).indices  # (B, S, K)
    rows = torch.arange(points.shape[0], device=points.device)[:, None, None]
    return points[rows, index] - centres[:, :, None, :]  # (B, S, K, 3)


class PointEncoder(nn.Module):
    """Point-BERT-shaped encoder: FPS patches -> shared PointNet + centre embedding -> transformer.

    Trained from scratch or pre-trained on the procedural library (`llm_frontend.pretrain`; the
    paper uses a pretrained Point-BERT); dropout is zero so train and eval modes compute the same
    function.
    """

    def __init__(self, config: PointEncoderConfig = PointEncoderConfig()):
        super().__init__()
        self.config = config
        width = config.width
        self.patch_network = nn.Sequential(nn.Linear(3, width), nn.GELU(), nn.Linear(width, width))
        self.patch_projection = nn.Sequential(nn.GELU(), nn.Linear(width, width))
        self.centre_embedding = nn.Sequential(nn.Linear(3, width), nn.GELU(), nn.Linear(width, width))
        layer = nn.TransformerEncoderLayer(width, config.heads, dim_feedforward=4 * width, dropout=0.0,
                                           activation="gelu", batch_first=True, norm_first=True)
        self.blocks = nn.TransformerEncoder(layer, config.depth, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(width)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        """Encode object point clouds into patch tokens.

        Args:
            points: (B, N, 3) float, in the object frame O, already centred on the object and
                scaled into the unit sphere by the caller (the encoder does not normalise).
                N >= max(num_groups, group_size).

        Returns:
            (B, G, C) tokens, G = num_groups in farthest-point order, C = width.

        Raises:
            ValueError: wrong shape or dtype, too few points, or non-finite coordinates.
        """
        return self.encode(points)[0]

    def encode(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """`forward`'s tokens (B, G, C) and the patch centres (B, G, 3) they belong to."""
        config = self.config
        check_points(points, max(config.group_size, config.num_groups))
        points = points.to(self.norm.weight.dtype)
        rows = torch.arange(points.shape[0], device=points.device)[:, None]
        centres = points[rows, farthest_point_sample(points, config.num_groups)]  # (B, G, 3)
        neighbours = group_neighbours(points, centres, config.group_size)  # (B, G, K, 3)
        patches = self.patch_network(neighbours).amax(dim=2)  # (B, G, C): max-pool over K
        tokens = self.patch_projection(patches) + self.centre_embedding(centres)  # (B, G, C)
        return self.norm(self.blocks(tokens)), centres


def save_encoder(encoder: PointEncoder, path: str | Path, metadata: dict | None = None) -> Path:
    """Write an encoder's weights and config (and ``metadata``, JSON) to one safetensors file, atomically."""
    from safetensors.torch import save

    from graspopt.fileio import atomic_write

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = {CONFIG_KEY: json.dumps(dataclasses.asdict(encoder.config)), "metadata": json.dumps(metadata or {})}
    return atomic_write(path, save({k: v.detach().contiguous().cpu() for k, v in encoder.state_dict().items()},
                                   metadata=header))


def read_encoder_file(path: str | Path) -> tuple[PointEncoderConfig, dict, dict]:
    """(config, weights, metadata) of a file written by `save_encoder`.

    Raises:
        ValueError: missing file, or not an encoder file.
    """
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"encoder weights not found: {path} (pre-train one with `python -m llm_frontend.pretrain`)")
    try:
        with safe_open(path, "pt") as handle:
            header = handle.metadata() or {}
        config = PointEncoderConfig(**json.loads(header[CONFIG_KEY]))
        weights = load_file(path)
    except (SafetensorError, KeyError, TypeError, json.JSONDecodeError, OSError) as error:
        raise ValueError(f"{path} is not a point-encoder file written by save_encoder: {error!r}") from error
    return config, weights, json.loads(header.get("metadata", "{}"))


def load_encoder(path: str | Path, expected: PointEncoderConfig | None = None) -> PointEncoder:
    """A `PointEncoder` with the weights of ``path``; with ``expected``, its config must match.

    Raises:
        ValueError: the file is unreadable or was written for another encoder config.
    """
    config, weights, _ = read_encoder_file(path)
    if expected is not None and config != expected:
        raise ValueError(f"{path} holds an encoder of config {config}, the model asks for {expected}")
    encoder = PointEncoder(config)
    encoder.load_state_dict(weights)
    return encoder
