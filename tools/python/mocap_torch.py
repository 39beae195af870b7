"""mocap-retarget in PyTorch: the paper's network with mocap-nn's tensor names and layouts,
its loss, its shuffle, our dataset folders and our checkpoint format. What
`tools/python/train_torch.py` trains with, and what `nn/benches/torch_train_step.py` measures.

A checkpoint written here loads in `mocap retarget --model` and `mocap eval --model`, and one
written by `mocap train` loads here (weights, Adam's moments, the run's position).
"""
import json
import math
import os

import numpy as np
import torch
from torch import nn

MASK = (1 << 64) - 1
CHECKPOINT_FORMAT = "mocap-nn checkpoint 1"


class Retargeter(nn.Module):
    """Jang et al. 2018, Table 1, with mocap-nn's names. Windows are (batch, frames, channels);
    the convolutions run on the transposed (batch, channels, frames). The bottleneck is
    flattened time-major (frame by frame, channels within a frame), as mocap-nn flattens it."""

    def __init__(self, frames=240, channels=69, ratios=5, widths=(64, 128, 256), kernel=7):
        super().__init__()
        w1, w2, w3 = widths
        pad = kernel // 2
        conv = lambda i, o: nn.Conv1d(i, o, kernel, padding=pad)
        self.config = {"frames": frames, "channels": channels, "ratios": ratios,
                       "widths": list(widths), "kernel": kernel}
        self.latent_frames, self.width = frames // 8, w3
        self.encoder = nn.ModuleDict({"conv1": conv(channels, w1), "conv2": conv(w1, w2), "conv3": conv(w2, w3)})
        self.latent = nn.ModuleDict({"dense": nn.Linear(self.latent_frames * w3 + ratios, self.latent_frames * w3)})
        self.decoder = nn.ModuleDict({"conv1": conv(w3, w3), "conv2": conv(w3, w2), "conv3": conv(w2, w1), "conv4": conv(w1, channels)})

    def encode(self, x, z):
        h = x.transpose(1, 2)
        for name in ("conv1", "conv2", "conv3"):
            h = nn.functional.max_pool1d(torch.relu(self.encoder[name](h)), 2)
        flat = h.transpose(1, 2).flatten(1)  # time-major, as mocap-nn
        dense = nn.functional.elu(self.latent["dense"](torch.cat([flat, z], dim=1)))
        return dense.view(-1, self.latent_frames, self.width)

    def decode(self, latent):
        h = latent.transpose(1, 2)
        for name in ("conv1", "conv2", "conv3"):
            h = nn.functional.interpolate(torch.relu(self.decoder[name](h)), scale_factor=2, mode="nearest")
        return self.decoder["conv4"](h).transpose(1, 2)

    def forward(self, x, z):
        return self.decode(self.encode(x, z))


def training_loss(output, target, reconstruction=1.0, smoothness=0.2, real=None, counts=None):
    """SPEC.md's loss on standardized values: the three terms (total, mse, smoothness).

    `real` (a tensor, per window): the frames of real motion at each window's start; the
    frames after (a short clip's last pose, held) are in neither term. `counts`: the two
    terms' denominators (squares counted) when this is one process's share of a larger batch,
    so that the shares add up to the whole batch's means; by default this batch's own."""
    if real is None:
        real = torch.full((output.shape[0],), output.shape[1], device=output.device)
    frames = torch.arange(output.shape[1], device=output.device)
    mask = (frames[None, :] < real.to(output.device)[:, None]).to(output.dtype)[:, :, None]
    pairs = mask[:, 1:]  # frame t and t - 1 both real: real frames are a prefix
    if counts is None:
        counts = (float(mask.sum()) * output.shape[2], float(pairs.sum()) * output.shape[2])
    mse = (((output - target) ** 2) * mask).sum() / counts[0]
    smooth = (((output[:, 1:] - output[:, :-1]) ** 2) * pairs).sum() / counts[1]
    return reconstruction * mse + smoothness * smooth, mse, smooth


def loss_counts(real, channels):
    """The denominators of `training_loss` for windows with these real frames."""
    real = [int(r) for r in real]
    return float(sum(real) * channels), float(sum(r - 1 for r in real) * channels)


class Rng:
    """mocap-nn's generator (`nn/src/rng.rs`: xoshiro256** seeded by splitmix64), so that an
    epoch's shuffle here is the one `mocap train` draws."""

    def __init__(self, seed):
        mix = seed & MASK
        state = []
        for _ in range(4):
            mix = (mix + 0x9E3779B97F4A7C15) & MASK
            z = mix
            z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
            z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
            state.append(z ^ (z >> 31))
        self.s = state

    def next_u64(self):
        s = self.s
        rotl = lambda x, k: ((x << k) | (x >> (64 - k))) & MASK
        result = (rotl((s[1] * 5) & MASK, 7) * 9) & MASK
        t = (s[1] << 17) & MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = rotl(s[3], 45)
        return result

    def below(self, bound):
        return ((self.next_u64() >> 32) * bound) >> 32

    def shuffle(self, items):
        for i in range(len(items) - 1, 0, -1):
            j = self.below(i + 1)
            items[i], items[j] = items[j], items[i]


def cosine_rate(schedule, step):
    """The learning rate of step `step` (from 0) under `mocap train --lr-end`'s schedule
    (`CosineSchedule::rate`): half a cosine from `start` down to `end` at the last step."""
    last = max(schedule["steps"] - 1, 1)
    progress = min(step / last, 1.0)
    return schedule["end"] + (schedule["start"] - schedule["end"]) * 0.5 * (1.0 + math.cos(math.pi * progress))


def input_noise(x_std, cm):
    """Per channel of X (standardized), the noise that Gaussian noise of RMS length `cm` on each
    joint position gives, as `mocap train --noise-cm` computes it (`input_noise` in
    cli/src/train.rs): none on the reference point, the difference of two positions on the root
    velocities, the turn of a line 20 cm long on the yaw velocity."""
    channels = len(x_std)
    cm = cm / math.sqrt(3.0)
    noise = []
    for c in range(channels):
        if c < 3:
            value = 0.0
        elif c + 3 == channels or c + 2 == channels:
            value = cm * math.sqrt(2.0)
        elif c + 1 == channels:
            value = cm * math.sqrt(2.0) / 10.0
        else:
            value = cm
        noise.append(float(np.float32(value / float(x_std[c]))))
    return noise


def corrupt(x, corruption, seed, step, rank=0, world=1):
    """`mocap train`'s denoising corruption of a batch `x (windows, frames, channels)` for step
    `step`: with chance `hold` a frame repeats the one before (after that one's own repeat, so
    runs of frames hold), then Gaussian noise of each channel's deviation times the window's
    share (uniform in 0 to 1). The same distribution as mocap-nn's `Corruption::apply`, drawn
    from torch's generator seeded by (seed, step) rather than from its stream: a run resumed
    in the other trainer goes on with other draws. Under DistributedDataParallel `x` is process
    `rank`'s share of the batch (its windows `rank::world`): the draws are the whole batch's,
    whatever the processes."""
    if corruption is None:
        return x
    generator = torch.Generator(device="cpu")
    generator.manual_seed(((seed * 0x9E3779B97F4A7C15) ^ (step * 0xD1B54A32D192ED03)) & (MASK >> 1))
    mine, frames, channels = x.shape
    windows = mine * world
    share = torch.rand(windows, generator=generator)[rank::world]
    held = (torch.rand(windows, frames, generator=generator) < corruption["hold"])[rank::world]
    held[:, 0] = False
    frame = torch.arange(frames).expand(mine, frames)
    source = torch.cummax(torch.where(held, torch.zeros_like(frame), frame), dim=1).values
    noise = torch.randn(windows, frames, channels, generator=generator)[rank::world]
    deviation = torch.tensor(corruption["noise"], dtype=torch.float32)
    source = source.to(x.device)
    x = torch.gather(x, 1, source[:, :, None].expand(mine, frames, channels))
    return x + (share[:, None, None] * deviation[None, None, :] * noise).to(x.device, x.dtype)


def epoch_order(seed, epoch, windows):
    """The order of windows in an epoch, as `Trainer::epoch_order` draws it."""
    order = list(range(windows))
    Rng(seed ^ ((epoch * 0x9E3779B97F4A7C15) & MASK)).shuffle(order)
    return order


FIXED_POINT = 4294967296.0


def _moments_stats(moments):
    """Means and floored deviations from exact sums, in mocap-dataset's arithmetic."""
    n = float(max(moments["frames"], 1))
    mean = [float(int(s)) / FIXED_POINT / n for s in moments["sum"]]
    # math.sqrt, as Rust's sqrt: `** 0.5` may round the other way.
    deviation = [math.sqrt(max(float(int(q)) / FIXED_POINT / n - m * m, 0.0))
                 for q, m in zip(moments["squares"], mean)]
    floor = 1e-3 * max(deviation)
    return (np.array(mean, dtype=np.float32), np.array([max(d, floor) for d in deviation], dtype=np.float32))


class Datasets:
    """Dataset folders written by `mocap prepare`, read as `mocap train` reads them: memory-
    mapped, X through its index (format 2; format 1 has one X row per row), the training and
    validation rows of every folder in order (less those of clips whose path has a text of
    `leave_out`), statistics pooled from the exact sums."""

    def __init__(self, folders, max_windows=None, leave_out=()):
        self.folders = folders
        self.parts = []
        named = set()
        for folder in folders:
            load = lambda name: np.load(os.path.join(folder, name), mmap_mode="r")
            with open(os.path.join(folder, "manifest.json")) as f:
                manifest = json.load(f)
            X, Y, Z = load("X.npy"), load("Y.npy"), load("Z.npy")
            index = load("X_index.npy") if os.path.exists(os.path.join(folder, "X_index.npy")) else np.arange(Y.shape[0])
            # Format 3: per row, the frames of real motion (a short clip padded to a window).
            real = (np.asarray(load("real_frames.npy")) if os.path.exists(os.path.join(folder, "real_frames.npy"))
                    else np.full(Y.shape[0], Y.shape[1], dtype=np.uint32))
            split = np.asarray(load("split.npy"))
            windows = manifest.get("windows", [])
            # Rows `prepare --hold-out` sent to validation (whole actions), as `mocap train` reads them.
            held = (np.array([bool(w.get("held_out", False)) for w in windows]) if len(windows) == Y.shape[0]
                    else np.zeros(Y.shape[0], dtype=bool))
            # `--leave-out`: rows of clips whose path has one of the texts are in no split.
            kept = np.ones(Y.shape[0], dtype=bool)
            if leave_out:
                clips = [w.get("clip", "") for w in windows]
                if len(clips) != Y.shape[0] or "" in clips:
                    raise SystemExit(f"{folder}: its manifest does not name each row's clip, so --leave-out "
                                     "cannot tell its rows apart")
                for text in leave_out:
                    hit = np.array([text in c for c in clips])
                    if hit.any():
                        named.add(text)
                    kept &= ~hit
            stats = {n: np.asarray(load(f"{n}.npy")) for n in ["X_mean", "X_std", "Y_mean", "Y_std"]}
            self.parts.append({"X": X, "Y": Y, "Z": Z, "index": index, "real": real, "split": split, "stats": stats,
                               "moments": manifest.get("training_moments"), "kept": kept, "held": held})
        for text in leave_out:
            if text not in named:
                raise SystemExit(f"--leave-out {json.dumps(text)}: no clip of the datasets has it in its path")
        if len(self.parts) == 1:
            s = self.parts[0]["stats"]
            self.stats = {"x_mean": s["X_mean"], "x_std": s["X_std"], "y_mean": s["Y_mean"], "y_std": s["Y_std"]}
        else:
            pooled = {}
            for key in ("x", "y"):
                moments = [p["moments"][key] for p in self.parts]
                total = {"frames": sum(m["frames"] for m in moments),
                         "sum": [sum(int(m["sum"][k]) for m in moments) for k in range(len(moments[0]["sum"]))],
                         "squares": [sum(int(m["squares"][k]) for m in moments) for k in range(len(moments[0]["sum"]))]}
                pooled[f"{key}_mean"], pooled[f"{key}_std"] = _moments_stats(total)
            self.stats = pooled
        rows = lambda mask: [(d, r) for d, p in enumerate(self.parts) for r in np.flatnonzero(mask(p) & p["kept"])]
        self.training = rows(lambda p: p["split"] == 0)[: max_windows]
        # Validation in `mocap train`'s two groups, each at most a ninth of --max-windows: the
        # actions held out whole, and the validation clips of the actions trained on.
        limit = None if max_windows is None else -(-max_windows // 9)
        self.held_out = rows(lambda p: (p["split"] == 1) & p["held"])[:limit]
        self.other = rows(lambda p: (p["split"] == 1) & ~p["held"])[:limit]
        self.validation = self.held_out + self.other
        first = self.parts[0]["Y"]
        self.frames, self.channels = first.shape[1], first.shape[2]

    def real_frames(self, rows):
        """The real frames of these (dataset, row) pairs, as an int64 tensor."""
        return torch.tensor([int(self.parts[d]["real"][r]) for d, r in rows], dtype=torch.int64)

    def batch(self, rows):
        """Standardized (x, y, z) of these (dataset, row) pairs, as float32 tensors."""
        s = self.stats
        x = np.stack([self.parts[d]["X"][self.parts[d]["index"][r]] for d, r in rows])
        y = np.stack([self.parts[d]["Y"][r] for d, r in rows])
        z = np.stack([self.parts[d]["Z"][r] for d, r in rows])
        x = ((x - s["x_mean"]) / s["x_std"]).astype(np.float32)
        y = ((y - s["y_mean"]) / s["y_std"]).astype(np.float32)
        return torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(np.ascontiguousarray(z, dtype=np.float32))

    def stats_json(self):
        return json.dumps({k: [float(v) for v in self.stats[k]] for k in ("x_mean", "x_std", "y_mean", "y_std")})


def load_checkpoint(path, device="cpu"):
    """A mocap-nn checkpoint: (model, metadata, Adam's moments by parameter name or None)."""
    from safetensors import safe_open
    with safe_open(path, "pt", device="cpu") as f:
        meta = f.metadata()
        if meta.get("format") != CHECKPOINT_FORMAT:
            raise ValueError(f"{path}: not a mocap-nn checkpoint")
        config = json.loads(meta["config"])
        model = Retargeter(config["frames"], config["channels"], config["ratios"], tuple(config["widths"]), config["kernel"])
        names = [k for k in f.keys() if not k.startswith("optimizer.")]
        model.load_state_dict({k: f.get_tensor(k) for k in names})
        moments = None
        if "adam" in meta:
            moments = {k: (f.get_tensor(f"optimizer.exp_avg.{k}"), f.get_tensor(f"optimizer.exp_avg_sq.{k}")) for k in names}
    return model.to(device), meta, moments


def save_checkpoint(path, model, stats_json, adam=None, training=None):
    """Writes mocap-nn's checkpoint format atomically: weights under their names, Adam's moments
    under optimizer.exp_avg.<name> / optimizer.exp_avg_sq.<name>, JSON metadata."""
    from safetensors.torch import save_file
    tensors = {k: v.detach().float().cpu().contiguous() for k, v in model.state_dict().items()}
    meta = {"format": CHECKPOINT_FORMAT, "config": json.dumps(model.config)}
    if stats_json is not None:
        meta["stats"] = stats_json
    if adam is not None:
        optimizer, config = adam
        params = dict(model.named_parameters())
        step = 0
        for name, p in params.items():
            state = optimizer.state.get(p, {})
            for kind in ("exp_avg", "exp_avg_sq"):
                moment = state.get(kind)
                moment = torch.zeros_like(p) if moment is None else moment
                tensors[f"optimizer.{kind}.{name}"] = moment.detach().float().cpu().contiguous().clone()
            if "step" in state:
                step = int(state["step"])
        meta["adam"] = json.dumps({"config": config, "step": step})
        meta["training"] = json.dumps(training)
    folder = os.path.dirname(os.path.abspath(path))
    temporary = os.path.join(folder, f".{os.path.basename(path)}.partial-{os.getpid()}")
    save_file(tensors, temporary, metadata=meta)
    with open(temporary, "rb") as f:
        os.fsync(f.fileno())
    os.replace(temporary, path)
