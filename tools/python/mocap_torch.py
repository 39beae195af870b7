"""mocap-retarget in PyTorch: the paper's network with mocap-nn's tensor names and layouts,
its loss, its shuffle, our dataset folders and our checkpoint format; and the learned
denoiser of `mocap train-denoiser` (`load_denoiser`), which computes what `--denoiser` does. What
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


DENOISER_FORMAT = "mocap-nn denoiser 1"
NOISE_TRIM = 3.0  # mocap_nn::NOISE_TRIM
SURE_SEGMENT_FRAMES = 120  # mocap_nn::SURE_SEGMENT_FRAMES


def _upper_median(values):
    """The element at index len // 2 of the sorted values, as Rust's select_nth_unstable."""
    flat = values.flatten()
    return flat.sort().values[flat.numel() // 2]


def _fourth_differences(values):
    v = values
    return v[:-4] - 4 * v[1:-3] + 6 * v[2:-2] - 4 * v[3:-1] + v[4:]


def noise_estimate(values):
    """mocap_nn::noise_estimate: the white noise's deviation on `values (frames, channels)`
    from the median absolute fourth difference; under five frames, 0."""
    if values.shape[0] < 5:
        return 0.0
    return float(_upper_median(_fourth_differences(values.double()).abs())) / 0.6745 / math.sqrt(70.0)


def noise_covariance(values):
    """mocap_nn::noise_covariance: the covariance across channels (cm^2) of the white noise on
    `values (frames, channels)`, from the fourth differences of the frames whose difference
    is at most NOISE_TRIM times the median length; under five frames, zeros."""
    frames, channels = values.shape
    if frames < 5:
        return torch.zeros(channels, channels, dtype=torch.float64)
    d = _fourth_differences(values.double())
    lengths = d.pow(2).sum(dim=1).sqrt()
    kept = d[lengths <= NOISE_TRIM * _upper_median(lengths)]
    return kept.T @ kept / (70.0 * max(kept.shape[0], 1))


SPECTRUM_SEGMENT_FRAMES = 128  # mocap_nn::SPECTRUM_SEGMENT_FRAMES
NOISE_BAND_FROM_HZ = 8.0  # mocap_nn::NOISE_BAND_FROM_HZ
NOISE_HOLD_BANDS_HZ = (8.0, 10.0, 12.0, 14.0)  # mocap_nn::NOISE_HOLD_BANDS_HZ


def _bin_of(hz):
    return int(math.floor(hz * SPECTRUM_SEGMENT_FRAMES / 60.0 + 0.5))


def noise_lag_covariances(values, max_lag):
    """mocap_nn::noise_lag_covariances: the noise's covariance across channels at lags 0 to
    `max_lag` (`lags[l][a, b]` = E[n_a(t + l) n_b(t)], cm^2): the white floor at lag 0, plus
    the excess over it of Welch's spectrum of the first differences above NOISE_BAND_FROM_HZ
    (stretches of SPECTRUM_SEGMENT_FRAMES every half of that, Hann-windowed, those whose band
    is over NOISE_TRIM times the median power left out; each bin's level the median point's
    times the points), held under the band at the least mean excess of NOISE_HOLD_BANDS_HZ,
    spread across channels as the band's power beyond the floor."""
    white = noise_covariance(values)
    frames, channels = values.shape
    lags = [white] + [torch.zeros(channels, channels, dtype=torch.float64) for _ in range(max_lag)]
    n = SPECTRUM_SEGMENT_FRAMES
    if frames < n + 1:
        return lags
    v = values.double()
    d = v[1:] - v[:-1]
    t = torch.arange(n, dtype=torch.float64)
    hann = 0.5 - 0.5 * torch.cos(2 * math.pi * t / n)
    energy = float((hann * hann).sum())
    lo = _bin_of(NOISE_BAND_FROM_HZ)
    w = 2 * math.pi * torch.arange(lo, n // 2 + 1, dtype=torch.float64) / n
    scale = torch.sqrt(energy * (2 - 2 * torch.cos(w)))
    cos_basis = hann[None] * torch.cos(w[:, None] * t[None]) / scale[:, None]
    sin_basis = hann[None] * torch.sin(w[:, None] * t[None]) / scale[:, None]
    starts = [i * (n // 2) for i in range(frames) if i * (n // 2) + n < frames]
    stretches = torch.stack([d[s:s + n] for s in starts])
    re = torch.einsum("bt,stc->sbc", cos_basis, stretches)
    im = torch.einsum("bt,stc->sbc", sin_basis, stretches)
    powers = (re * re + im * im).sum(dim=(1, 2))
    keep = powers <= NOISE_TRIM * _upper_median(powers)
    re, im = re[keep], im[keep]
    count = re.shape[0]
    bins = re.shape[1]
    power = (re * re + im * im).sum(dim=0) / count
    cross = (torch.einsum("sbc,sbd->cd", re, re) + torch.einsum("sbc,sbd->cd", im, im)) / count
    width = 3 if channels % 3 == 0 else 1
    points = channels // width
    by_point = power.view(bins, points, width).sum(dim=2)
    level = torch.stack([_upper_median(row) for row in by_point]) * points
    excess = torch.clamp(level - torch.trace(white), min=0.0)
    held = min(float(excess[_bin_of(a) - lo:_bin_of(b) - lo].mean())
               for a, b in zip(NOISE_HOLD_BANDS_HZ[:-1], NOISE_HOLD_BANDS_HZ[1:]))
    excess_cross = cross - white * bins
    total = float(torch.trace(excess_cross))
    if bool((excess <= 0).all()) or total <= 0:
        return lags
    spread = excess_cross / total
    full = torch.cat([torch.full((lo,), held, dtype=torch.float64), excess])
    k = torch.arange(n // 2 + 1, dtype=torch.float64)
    weight = torch.full_like(k, 2.0)
    weight[0] = weight[-1] = 1.0
    for l in range(max_lag + 1):
        c = float((weight * full * torch.cos(2 * math.pi * k * l / n)).sum()) / n
        lags[l] = lags[l] + c * spread
    return lags


def sure_segments(real):
    """The stretches (from, to) on which a bank's blend is chosen: SURE_SEGMENT_FRAMES long,
    every half of that, the last ending at `real`."""
    length = SURE_SEGMENT_FRAMES
    if real <= length:
        return [(0, real)]
    hop = length // 2
    segments = [(start, start + length) for start in range(0, real - length + 1, hop)]
    if segments[-1][1] < real:
        segments.append((real - length, real))
    return segments


def choose_blend(levels, products, penalties):
    """mocap_nn::BankBlend::choose: (lower or None, upper, share, level, risk) of least
    estimated risk among the pairs (nothing, filter 0) and (filter i - 1, filter i)."""
    best = None
    for lower, upper in [(None, 0)] + [(u - 1, u) for u in range(1, len(levels))]:
        if lower is None:
            p = q = d_lower = 0.0
        else:
            p, q, d_lower = float(products[lower, lower]), float(products[lower, upper]), float(penalties[lower])
        r, d_upper = float(products[upper, upper]), float(penalties[upper])
        risk = lambda a: (1 - a) ** 2 * p + 2 * a * (1 - a) * q + a * a * r + 2 * ((1 - a) * d_lower + a * d_upper)
        curvature = p - 2 * q + r
        if curvature > 0:
            share = min(max((p - q - (d_upper - d_lower)) / curvature, 0.0), 1.0)
        else:
            share = 1.0 if risk(1.0) < risk(0.0) else 0.0
        start = 0.0 if lower is None else levels[lower]
        blend = (lower, upper, share, start + share * (levels[upper] - start), risk(share))
        if best is None or blend[4] < best[4]:
            best = blend
    return best


class Denoiser(nn.Module):
    """mocap-nn's learned denoiser of capture (`mocap train-denoiser`), loaded by
    `load_denoiser`: a clip's joints `(frames, 63)` (the normalized source's joints relative to
    its reference point in its facing, cm: SPEC.md's features' points 1 to 21) in, cleaned out,
    as `mocap_nn::Denoiser::denoise` computes them. The linear branch is a bank of Conv1d filters
    (`linear.i`), each stretch of 2 s blended by Stein's unbiased risk estimate, or one filter
    (`linear`); the optional deep branch (`deep.i`) is Conv1d layers with ELU between."""

    def __init__(self, config, mean, std):
        super().__init__()
        self.config = config
        c, k = config["channels"], config["linear_kernel"]
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.tensor(std, dtype=torch.float32))
        filters = max(len(config["levels"]), 1)
        if config["levels"]:
            self.linear = nn.ModuleList([nn.Conv1d(c, c, k, padding=k // 2) for _ in range(filters)])
        else:
            self.linear = nn.Conv1d(c, c, k, padding=k // 2)
        layers = []
        for i in range(config["layers"]):
            inputs = c + int(config["noise_input"]) if i == 0 else config["width"]
            outputs = c if i + 1 == config["layers"] else config["width"]
            layers.append(nn.Conv1d(inputs, outputs, config["kernel"], padding=config["kernel"] // 2))
        self.deep = nn.ModuleList(layers)

    def reach(self):
        c = self.config
        return max(c["linear_kernel"] // 2, c["layers"] * (c["kernel"] // 2))

    def _bank(self, standardized, noisy):
        """The bank's answer on `standardized (padded frames, channels)` for the clip `noisy`."""
        levels = self.config["levels"]
        filters, channels = len(levels), self.config["channels"]
        reach, half = self.reach(), self.config["linear_kernel"] // 2
        frames = noisy.shape[0]
        weight = torch.cat([f.weight for f in self.linear])
        bias = torch.cat([f.bias for f in self.linear])
        answers = nn.functional.conv1d(standardized.T[None], weight, bias, padding=half)[0].T
        by_filter = answers.view(-1, filters, channels)
        lags = noise_lag_covariances(noisy, half)
        inner = by_filter[reach:reach + frames].double()
        running = torch.cat([torch.zeros(1, filters, filters, dtype=torch.float64),
                             torch.einsum("tfc,tgc->tfg", inner, inner).cumsum(0)])
        std = self.std.double()

        kernel = 2 * half + 1

        def penalty_table(f):
            """table[k][j]: how tap k's share of a frame's answer moves with the noise on the
            value j - half frames from that frame (mocap_nn's PenaltyParts)."""
            w = self.linear[f].weight.double() / std[None, :, None]  # (out c, in from, kernel)
            table = torch.zeros(kernel, kernel, dtype=torch.float64)
            for j in range(kernel):
                lag = j - half
                if abs(lag) >= len(lags):
                    continue
                # E[n_from(t + lag) n_c(t)], indexed [from, c].
                together = lags[lag] if lag >= 0 else lags[-lag].T
                table[:, j] = (w * together.T[:, :, None]).sum(dim=(0, 1))
            return table

        tables = [penalty_table(f) for f in range(filters)]

        def penalty(f, start, end):
            """mocap_nn's PenaltyParts::over: the frames whose taps all read inside the window
            at once, the others one by one (their taps reading the padding's copies)."""
            if end <= start:
                return 0.0
            table = tables[f]
            interior = float(torch.diagonal(table).sum())
            inner_start, inner_end = half, max(frames - half, half)
            inside = range(max(start, inner_start), min(end, inner_end))
            total = len(inside) * interior
            for t in range(start, end):
                if t not in inside:
                    total += float(sum(table[k, min(max(t + k - half, 0), frames - 1) - t + half]
                                       for k in range(kernel)))
            return total

        blends = []
        for start, end in sure_segments(frames):
            products = running[end] - running[start]
            penalties = [penalty(f, start, end) for f in range(filters)]
            blends.append(((start + end) // 2, choose_blend(levels, products, penalties)))

        def shares_of(blend):
            lower, upper, share = blend[0], blend[1], blend[2]
            shares = [0.0] * filters
            if lower is not None:
                shares[lower] += 1.0 - share
            shares[upper] += share
            return shares

        out = torch.zeros_like(standardized)
        centres = [centre for centre, _ in blends]
        for t in range(frames):
            after = sum(1 for centre in centres if centre <= t)
            if 0 < after < len(blends):
                (c0, b0), (c1, b1) = blends[after - 1], blends[after]
                a = (t - c0) / (c1 - c0)
                shares = [(1 - a) * x + a * y for x, y in zip(shares_of(b0), shares_of(b1))]
            else:
                shares = shares_of(blends[after - 1][1] if after else blends[0][1])
            row = out[reach + t]
            for f, share in enumerate(shares):
                if share != 0.0:
                    row += torch.tensor(share, dtype=out.dtype) * by_filter[reach + t, f]
        return out

    @torch.no_grad()
    def denoise(self, noisy):
        """One clip's values `(frames, channels)` cleaned, whole."""
        noisy = noisy.float()
        frames = noisy.shape[0]
        if frames == 0:
            return noisy.clone()
        reach = self.reach()
        padded = torch.cat([noisy[:1].expand(reach, -1), noisy, noisy[-1:].expand(reach, -1)])
        standardized = (padded - self.mean) / self.std
        if self.config["levels"]:
            out = self._bank(standardized, noisy)
        else:
            out = self.linear(standardized.T[None])[0].T
        if self.deep:
            h = standardized
            if self.config.get("detrend"):
                half = self.config["linear_kernel"] // 2
                sums = torch.cat([torch.zeros(1, h.shape[1]), h.cumsum(0)])
                rows = []
                for t in range(h.shape[0]):
                    start, end = max(t - half, 0), min(t + half + 1, h.shape[0])
                    rows.append(h[t] - (sums[end] - sums[start]) / (end - start))
                h = torch.stack(rows)
            if self.config["noise_input"]:
                level = torch.full((h.shape[0], 1), noise_estimate(noisy))
                h = torch.cat([h, level], dim=1)
            h = h.T[None]
            for i, layer in enumerate(self.deep):
                if i > 0:
                    h = nn.functional.elu(h)
                h = layer(h)
            out = out + h[0].T
        return (padded + out)[reach:reach + frames]


def load_denoiser(path):
    """A `mocap train-denoiser` file as a `Denoiser`."""
    from safetensors import safe_open
    with safe_open(path, "pt", device="cpu") as f:
        meta = f.metadata() or {}
        if meta.get("format") != DENOISER_FORMAT:
            raise ValueError(f"{path}: not a mocap-nn denoiser")
        config, stats = json.loads(meta["config"]), json.loads(meta["stats"])
        model = Denoiser(config, stats["mean"], stats["std"])
        state = {name: f.get_tensor(name) for name in f.keys()}
        state["mean"], state["std"] = model.mean, model.std
        model.load_state_dict(state)
    return model
