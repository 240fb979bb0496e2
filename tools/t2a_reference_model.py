"""PyTorch reference of the Track2Act track-prediction network (docs/design.md §3), written from the design notes.

Modules carry the exact state_dict names of the reference checkpoints:
  vision_encoder.*   torchvision ResNet18 without fc, every BatchNorm2d replaced by GroupNorm(C/16, C)
  x_embedder         Linear(2H -> D)
  t_embedder.mlp.0/2 Linear(256 -> D), SiLU, Linear(D -> D) on the float32 frequency embedding of t
  y_embedder         Linear(1024 -> D) on concat(z0, zg)
  pos_embed          (1, P, D) fixed 2-D sin-cos table (only in the position-embedding variant)
  blocks.{i}         adaLN-Zero DiT blocks
  final_layer        adaLN final layer, Linear(D -> 2C)
  point_embedder     (only with point features, metadata point_features) Linear(2 * F -> D) on the start and goal
                     images' encoder maps sampled at each query point, added to that point's token
  context_embedder   (only with image tokens in context, metadata context_tokens) Linear(C -> D) on every cell of
  context_pos        one encoder stage's maps of the start and the goal image, plus the fixed 2-D sin-cos table
  context_type       context_pos (h*w, D) of its cells and a learned (2, D) start/goal embedding: 2 h w extra
                     tokens after the point tokens; the output is read from the point tokens only
  correlation_scale  (only with correlation, metadata correlation) per named stage: the start map sampled at the
  correlation_embedder  query point against every cell of the goal map (both centred on the goal map's mean and
                     normalised: cosine similarity), times correlation_scale[stage], softmax over the cells, times
                     the number of cells (mean 1); concatenated (sum of h*w) -> Linear(-> D), added to the token

Model input x is (N, C = 2H, P): channel 2*t + k holds coordinate k of step t; tokens are points.
The output is (N, 2C, P): eps in the first C channels, the variance interpolation value in the last C.

Also holds the deterministic weight generator shared with the C++ tests (tests/nn/nn_test_util.hpp), so that
large reference weights need not be committed: see `generated_tensor`.
Import this module from other tools (the sampler parity tool reuses `TrackDiT`).
"""

import math

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

import t2a_safetensors  # tools/, beside this file


# ---------------------------------------------------------------------------------------------------------------
# Vision encoder: ResNet18 with GroupNorm (torchvision names).


def group_norm(channels):
    return nn.GroupNorm(channels // 16, channels, eps=1e-5, affine=True)


class BasicBlockGN(nn.Module):
    def __init__(self, in_ch, out_ch, stride):
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride, 1, bias=False)
        self.bn1 = group_norm(out_ch)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, 1, 1, bias=False)
        self.bn2 = group_norm(out_ch)
        self.downsample = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride, 0, bias=False), group_norm(out_ch))

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        out = F.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return F.relu(out + identity)


class ResNet18GN(nn.Module):
    """ResNet18 without fc; input (N, 3, 128, 128) float values 0..255, output (N, 8 * width) = (N, 512) at the
    torchvision width 64. A narrower `width` (a multiple of 16: GroupNorm uses C/16 groups) keeps every name and
    only shrinks the channel counts; the C++ encoder reads the width from conv1.weight."""

    def __init__(self, width=64, pool_grid=1):
        super().__init__()
        if width <= 0 or width % 16 != 0:
            raise ValueError(f"ResNet18GN width must be a positive multiple of 16, got {width}")
        if pool_grid < 1:
            raise ValueError(f"ResNet18GN pool_grid must be >= 1, got {pool_grid}")
        # pool_grid g > 1 (this library's small models, metadata encoder_pool_grid): adaptive average pooling to a
        # g x g grid instead of one cell, flattened channel-major (c * g * g + i * g + j), so the embedding keeps
        # where things are in the image; g = 1 is torchvision's global average pooling.
        self.pool_grid = pool_grid
        self.embedding_size = 8 * width * pool_grid * pool_grid
        self.conv1 = nn.Conv2d(3, width, 7, 2, 3, bias=False)
        self.bn1 = group_norm(width)
        widths = [width, 2 * width, 4 * width, 8 * width]
        in_ch = width
        for i, w in enumerate(widths):
            stride = 1 if i == 0 else 2
            layer = nn.Sequential(BasicBlockGN(in_ch, w, stride), BasicBlockGN(w, w, 1))
            setattr(self, f"layer{i + 1}", layer)
            in_ch = w

    def forward_intermediates(self, x):
        out = {}
        x = F.max_pool2d(F.relu(self.bn1(self.conv1(x))), 3, 2, 1)
        out["stem"] = x
        for i in range(4):
            x = getattr(self, f"layer{i + 1}")(x)
            out[f"layer{i + 1}"] = x
        out["embedding"] = torch.flatten(F.adaptive_avg_pool2d(x, self.pool_grid), 1)
        return out

    def forward(self, x):
        return self.forward_intermediates(x)["embedding"]


# ---------------------------------------------------------------------------------------------------------------
# DiT


def modulate(x, shift, scale):
    return x * (1 + scale.unsqueeze(1)) + shift.unsqueeze(1)


def timestep_frequency_embedding(t, dim=256, max_period=10000):
    """[cos(t f_i), sin(t f_i)], f_i = exp(-ln(max_period) i / half), all in float32 (cosines first)."""
    half = dim // 2
    freqs = torch.arange(start=0, end=half, dtype=torch.float32, device=t.device)  # on t's device (CUDA too)
    freqs = torch.exp(-math.log(max_period) * freqs / half)
    args = t[:, None].float() * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


class TimestepEmbedder(nn.Module):
    def __init__(self, hidden, freq_dim=256):
        super().__init__()
        self.freq_dim = freq_dim
        self.mlp = nn.Sequential(nn.Linear(freq_dim, hidden), nn.SiLU(), nn.Linear(hidden, hidden))

    def forward(self, t):
        return self.mlp(timestep_frequency_embedding(t, self.freq_dim))


class Attention(nn.Module):
    def __init__(self, dim, num_heads):
        super().__init__()
        self.num_heads = num_heads
        self.head_dim = dim // num_heads
        self.scale = self.head_dim ** -0.5
        self.qkv = nn.Linear(dim, dim * 3, bias=True)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x):
        n, p, d = x.shape
        qkv = self.qkv(x).reshape(n, p, 3, self.num_heads, self.head_dim).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0], qkv[1], qkv[2]
        attn = ((q * self.scale) @ k.transpose(-2, -1)).softmax(dim=-1)
        x = (attn @ v).transpose(1, 2).reshape(n, p, d)
        return self.proj(x)


class Mlp(nn.Module):
    def __init__(self, dim, hidden):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU(approximate="tanh")
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class DiTBlock(nn.Module):
    def __init__(self, hidden, num_heads, mlp_ratio=4.0):
        super().__init__()
        self.norm1 = nn.LayerNorm(hidden, elementwise_affine=False, eps=1e-6)
        self.attn = Attention(hidden, num_heads)
        self.norm2 = nn.LayerNorm(hidden, elementwise_affine=False, eps=1e-6)
        self.mlp = Mlp(hidden, int(hidden * mlp_ratio))
        self.adaLN_modulation = nn.Sequential(nn.SiLU(), nn.Linear(hidden, 6 * hidden, bias=True))

    def forward(self, x, c):
        shift_msa, scale_msa, gate_msa, shift_mlp, scale_mlp, gate_mlp = self.adaLN_modulation(c).chunk(6, dim=1)
        x = x + gate_msa.unsqueeze(1) * self.attn(modulate(self.norm1(x), shift_msa, scale_msa))
        x = x + gate_mlp.unsqueeze(1) * self.mlp(modulate(self.norm2(x), shift_mlp, scale_mlp))
        return x


class FinalLayer(nn.Module):
    def __init__(self, hidden, out_channels):
        super().__init__()
        self.norm_final = nn.LayerNorm(hidden, elementwise_affine=False, eps=1e-6)
        self.linear = nn.Linear(hidden, out_channels, bias=True)
        self.adaLN_modulation = nn.Sequential(nn.SiLU(), nn.Linear(hidden, 2 * hidden, bias=True))

    def forward(self, x, c):
        shift, scale = self.adaLN_modulation(c).chunk(2, dim=1)
        return self.linear(modulate(self.norm_final(x), shift, scale))


def sincos_pos_embed_2d(dim, grid):
    """The fixed 2-D sin-cos table of DiT / MAE, (grid*grid, dim), float64."""
    gh = np.arange(grid, dtype=np.float64)
    gw = np.arange(grid, dtype=np.float64)
    mesh = np.meshgrid(gw, gh)
    mesh = np.stack(mesh, axis=0).reshape(2, 1, grid, grid)

    def one_d(d, pos):
        omega = np.arange(d // 2, dtype=np.float64) / (d / 2.0)
        omega = 1.0 / 10000 ** omega
        out = np.einsum("m,d->md", pos.reshape(-1), omega)
        return np.concatenate([np.sin(out), np.cos(out)], axis=1)

    return np.concatenate([one_d(dim // 2, mesh[0]), one_d(dim // 2, mesh[1])], axis=1)


ENCODER_STAGES = ("layer1", "layer2", "layer3", "layer4")


def stage_channels(stage, encoder_width):
    """Channels of an encoder stage's map: layer k has width * 2^(k-1)."""
    return encoder_width * 2 ** ENCODER_STAGES.index(stage)


def parse_point_features(text):
    """Metadata point_features 'layer2,layer3' -> ('layer2', 'layer3'); '' or 'none' -> ()."""
    if text is None or text.strip() in ("", "none"):
        return ()
    stages = tuple(s.strip() for s in text.split(","))
    for s in stages:
        if s not in ENCODER_STAGES:
            raise ValueError(f"point_features names '{s}', expected a comma list of {', '.join(ENCODER_STAGES)}")
    if len(set(stages)) != len(stages):
        raise ValueError(f"point_features names a stage twice: '{text}'")
    return stages


def correlation_distribution(start_map, goal_map, query_px, scale, image_size=128):
    """Where the query point's look appears in the goal image: (N, P, h w) softmax over the goal map's cells of
    scale * cos(q - mu, g_j - mu), q = start_map sampled at query_px (N, P, 2), g_j the goal map's cells (N, C, h, w;
    cell j = y * w + x), mu their mean. Normalised as F.normalize (eps 1e-12); C++: nn::correlation_distribution."""
    goal = goal_map.flatten(2)  # (N, C, h w)
    mu = goal.mean(dim=2, keepdim=True)
    q = F.normalize(sample_point_features(start_map, query_px, image_size) - mu.transpose(1, 2), dim=2)
    g = F.normalize(goal - mu, dim=1)
    return torch.softmax(scale * torch.bmm(q, g), dim=2)


def sample_point_features(fmap, query_px, image_size=128):
    """Bilinear samples of fmap (N, C, h, w) at query_px (N, P, 2) in image pixels (x, y) -> (N, P, C).
    Pixel x maps to feature column x * w / image_size - 0.5 (centres of cells, align_corners=False), clamped to the
    map (padding_mode='border'); the C++ side (nn::sample_feature_map) computes the same."""
    grid = (2.0 * query_px / image_size - 1.0).unsqueeze(1)  # (N, 1, P, 2)
    out = F.grid_sample(fmap, grid.to(fmap.dtype), mode="bilinear", padding_mode="border", align_corners=False)
    return out[:, :, 0].transpose(1, 2)


class TrackDiT(nn.Module):
    """The track denoiser. horizon H -> in_channels C = 2H; learn_sigma doubles the output channels.
    point_features (this library's small-model extension; empty in the reference): encoder stages whose maps of the
    start and the goal image are sampled at every query point, concatenated [start stages..., goal stages...] and
    projected by point_embedder onto that point's token, so a token sees the image where its point lies.
    correlation (the same kind of extension): stages whose start map, sampled at every query point, is compared with
    every cell of the goal map (correlation_distribution); the distributions are projected by correlation_embedder
    onto the token, so a token sees where its point's look went in the goal image."""

    def __init__(self, horizon=8, hidden=1024, depth=24, num_heads=16, mlp_ratio=4.0, num_points=400,
                 learn_sigma=True, pos_embed=False, with_vision_encoder=True, y_dim=None, encoder_width=64,
                 encoder_pool_grid=1, point_features=(), context_tokens=None, image_size=128,
                 correlation=()):
        super().__init__()
        self.point_features = tuple(point_features)
        self.correlation = tuple(correlation)
        self.image_size = image_size
        self.context_tokens = context_tokens or None
        if self.context_tokens is not None and self.context_tokens not in ENCODER_STAGES:
            raise ValueError(f"unknown context token stage '{self.context_tokens}'")
        if self.context_tokens and not with_vision_encoder:
            raise ValueError("image tokens in context need the vision encoder")
        for s in self.point_features:
            if s not in ENCODER_STAGES:
                raise ValueError(f"unknown point feature stage '{s}'")
        if self.point_features and not with_vision_encoder:
            raise ValueError("point features need the vision encoder")
        for s in self.correlation:
            if s not in ENCODER_STAGES:
                raise ValueError(f"unknown correlation stage '{s}'")
        if len(set(self.correlation)) != len(self.correlation):
            raise ValueError("correlation names a stage twice")
        if self.correlation and not with_vision_encoder:
            raise ValueError("correlation needs the vision encoder")
        self.in_channels = 2 * horizon
        self.out_channels = 2 * self.in_channels if learn_sigma else self.in_channels
        self.num_heads = num_heads
        if with_vision_encoder:
            self.vision_encoder = ResNet18GN(encoder_width, encoder_pool_grid)
        if y_dim is None:
            y_dim = 2 * 8 * encoder_width * encoder_pool_grid ** 2  # concat(z0, zg): 1024 at the released width
        self.x_embedder = nn.Linear(self.in_channels, hidden)
        self.t_embedder = TimestepEmbedder(hidden)
        self.y_embedder = nn.Linear(y_dim, hidden)
        if pos_embed:
            grid = int(round(math.sqrt(num_points)))
            assert grid * grid == num_points, "the sin-cos table needs a square number of points"
            table = torch.from_numpy(sincos_pos_embed_2d(hidden, grid)).float().unsqueeze(0)
            self.pos_embed = nn.Parameter(table, requires_grad=False)
        else:
            self.pos_embed = None
        self.blocks = nn.ModuleList([DiTBlock(hidden, num_heads, mlp_ratio) for _ in range(depth)])
        self.final_layer = FinalLayer(hidden, self.out_channels)
        if self.point_features:
            f = sum(stage_channels(s, encoder_width) for s in self.point_features)
            self.point_embedder = nn.Linear(2 * f, hidden)
        if self.correlation:
            cells = sum(self.stage_cells(s) ** 2 for s in self.correlation)
            self.correlation_embedder = nn.Linear(cells, hidden)
            self.correlation_scale = nn.Parameter(torch.full((len(self.correlation),), 10.0))
        if self.context_tokens:
            # Stage k (1-based) of the encoder has stride 4 * 2^(k-1): a 128-px image gives 32, 16, 8, 4 cells a side.
            grid = image_size // (4 * 2 ** ENCODER_STAGES.index(self.context_tokens))
            self.context_embedder = nn.Linear(stage_channels(self.context_tokens, encoder_width), hidden)
            table = torch.from_numpy(sincos_pos_embed_2d(hidden, grid)).float()
            self.context_pos = nn.Parameter(table, requires_grad=False)
            self.context_type = nn.Parameter(torch.zeros(2, hidden))

    def stage_cells(self, stage):
        """Cells a side of a stage's map: stage k (1-based) has stride 4 * 2^(k-1), 32, 16, 8, 4 at 128 px."""
        return self.image_size // (4 * 2 ** ENCODER_STAGES.index(stage))

    def map_stages(self):
        """The encoder stages whose maps encode_with_maps keeps."""
        context = (self.context_tokens,) if self.context_tokens else ()
        return tuple(dict.fromkeys(self.point_features + self.correlation + context))

    def has_point_inputs(self):
        return bool(self.point_features or self.correlation)

    def encode(self, img0, img_goal):
        """(N, 3, 128, 128) float 0..255 each -> y embedding input (N, 1024) = concat(z0, zg)."""
        return torch.cat([self.vision_encoder(img0), self.vision_encoder(img_goal)], dim=1)

    def encode_with_maps(self, img0, img_goal):
        """-> (z as encode, maps): maps[image][stage] (N, C, h, w) of the point-feature stages, image 0 = start."""
        a = self.vision_encoder.forward_intermediates(img0)
        b = self.vision_encoder.forward_intermediates(img_goal)
        z = torch.cat([a["embedding"], b["embedding"]], dim=1)
        return z, [{s: m[s] for s in self.map_stages()} for m in (a, b)]

    def point_inputs(self, maps, query_px):
        """(N, P, 2 F): the stages' maps of the start then the goal image sampled at query_px (N, P, 2), 128-px."""
        return torch.cat([sample_point_features(m[s], query_px) for m in maps for s in self.point_features], dim=2)

    def correlation_inputs(self, maps, query_px):
        """(N, P, sum h w): correlation_distribution of each correlation stage times its number of cells (mean 1, so
        that the projection sees inputs of the size of the other features), concatenated in the stages' order."""
        parts = []
        for k, s in enumerate(self.correlation):
            p = correlation_distribution(maps[0][s], maps[1][s], query_px, self.correlation_scale[k], self.image_size)
            parts.append(p * p.shape[2])
        return torch.cat(parts, dim=2)

    def embed_points(self, maps, query_px):
        """The per-point token offset (N, P, D): point_embedder(point features) + correlation_embedder(correlation
        distributions), of those the model has; None with neither."""
        offset = None
        if self.point_features:
            offset = self.point_embedder(self.point_inputs(maps, query_px))
        if self.correlation:
            c = self.correlation_embedder(self.correlation_inputs(maps, query_px))
            offset = c if offset is None else offset + c
        return offset

    def embed_context(self, maps):
        """The image tokens (N, 2 h w, D) of the context stage, start image first (row-major cells), or None."""
        if not self.context_tokens:
            return None
        tokens = []
        for k, m in enumerate(maps):
            cells = m[self.context_tokens].flatten(2).transpose(1, 2)  # (N, h w, C), cell = y * w + x
            tokens.append(self.context_embedder(cells) + self.context_pos + self.context_type[k])
        return torch.cat(tokens, dim=1)

    def extras(self, maps, query_px):
        """The per-prediction token inputs of the extensions, as keyword arguments of forward."""
        return {"points": self.embed_points(maps, query_px), "context": self.embed_context(maps)}

    def condition(self, t, z):
        return self.t_embedder(t) + self.y_embedder(z)

    def forward_with_intermediates(self, x, t, z, points=None, context=None):
        """x (N, C, P), t (N,) original timestep indices (float), z (N, 1024), points (N, P, D) the token offset of
        embed_points (point features only), context (N, K, D) the image tokens of embed_context (context tokens
        only) -> (out (N, 2C, P), dict)."""
        if (points is None) != (not self.has_point_inputs()):
            raise ValueError("point-feature and correlation models need the points' embedding, other models take none")
        if (context is None) != (not self.context_tokens):
            raise ValueError("context-token models need the image tokens, other models take none")
        inter = {}
        h = self.x_embedder(x.transpose(1, 2))
        if self.pos_embed is not None:
            h = h + self.pos_embed
        if points is not None:
            h = h + points
        inter["x_embed"] = h
        num_points = h.shape[1]
        if context is not None:
            h = torch.cat([h, context], dim=1)
        c = self.condition(t, z)
        inter["condition"] = c
        for i, block in enumerate(self.blocks):
            h = block(h, c)
            inter[f"block{i}"] = h
        out = self.final_layer(h[:, :num_points], c).transpose(1, 2)
        return out, inter

    def forward(self, x, t, z, points=None, context=None):
        return self.forward_with_intermediates(x, t, z, points, context)[0]


# ---------------------------------------------------------------------------------------------------------------
# Deterministic weights shared with the C++ tests.
#
# value_i = float32(u_i * s): u_i = (splitmix64(fnv1a64(name) + (i + 1) * G) >> 40) * 2^-23 - 1, uniform in [-1, 1),
# G = 0x9E3779B97F4A7C15, s = 1 / sqrt(fan_in) for tensors of two or more dimensions (fan_in = product of all
# but the first), 0.1 for 1-D biases; 1-D weights (norm affine) are float32(1 + 0.25 u_i). All arithmetic before
# the final rounding is exact or a single correctly rounded double operation, so C++ reproduces it bit for bit.

_M64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15


def fnv1a64(text):
    h = 0xCBF29CE484222325
    for b in text.encode("utf-8"):
        h ^= b
        h = (h * 0x100000001B3) & _M64
    return h


def generated_uniform(name, count):
    with np.errstate(over="ignore"):
        seed = np.uint64(fnv1a64(name))
        idx = np.arange(1, count + 1, dtype=np.uint64)
        z = seed + idx * np.uint64(_GOLDEN)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        z = z ^ (z >> np.uint64(31))
    return (z >> np.uint64(40)).astype(np.float64) * (2.0 ** -23) - 1.0


def generated_tensor(name, shape):
    shape = tuple(int(d) for d in shape)
    count = int(np.prod(shape)) if shape else 1
    u = generated_uniform(name, count)
    if len(shape) >= 2:
        fan_in = int(np.prod(shape[1:]))
        values = u * (1.0 / math.sqrt(fan_in))
    elif name.endswith(".bias"):
        values = u * 0.1
    elif name.endswith(".weight"):
        values = 1.0 + 0.25 * u
    else:
        values = u
    return torch.from_numpy(values.astype(np.float32).reshape(shape))


def fill_generated(module, skip=()):
    """Overwrites every parameter (except names in `skip`) with `generated_tensor` values."""
    with torch.no_grad():
        for name, p in module.named_parameters():
            if name in skip:
                continue
            p.copy_(generated_tensor(name, p.shape))


def fill_random(module, generator, skip=()):
    """Random non-zero weights of a sensible scale everywhere (for weights that are written to a file)."""
    with torch.no_grad():
        for name, p in module.named_parameters():
            if name in skip:
                continue
            u = torch.rand(p.shape, generator=generator, dtype=torch.float64) * 2 - 1
            if p.dim() >= 2:
                v = u / math.sqrt(float(np.prod(p.shape[1:])))
            elif name.endswith(".bias"):
                v = 0.1 * u
            else:
                v = 1.0 + 0.25 * u
            p.copy_(v.float())


# ---------------------------------------------------------------------------------------------------------------
# The safetensors writer for torch tensors over tools/t2a_safetensors.py (the `safetensors` package is not a
# dependency).

_DTYPES = {torch.float32: "F32", torch.float64: "F64", torch.float16: "F16", torch.uint8: "U8", torch.int64: "I64",
           torch.int32: "I32", torch.bfloat16: "BF16"}


def write_safetensors(path, tensors, metadata=None):
    """name -> torch tensor, in order; metadata: str -> str (t2a_safetensors.write)."""
    entries = []
    for name, t in tensors.items():
        t = t.detach().contiguous().cpu()
        if t.dtype not in _DTYPES:
            raise ValueError(f"tensor '{name}': dtype {t.dtype} cannot be written")
        data = (t.view(torch.int16) if t.dtype == torch.bfloat16 else t).numpy().tobytes()
        entries.append((name, _DTYPES[t.dtype], t.shape, data))
    t2a_safetensors.write(path, entries, metadata)
