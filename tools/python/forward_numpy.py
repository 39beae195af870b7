"""An independent reading of a mocap-nn checkpoint: parses the .safetensors file by hand and
runs the network's forward pass in NumPy with PyTorch's conventions (Conv1d weights
(out, in, k) applied as cross-correlation with zero padding k // 2, max-pool 2, nearest
upsampling, Linear (out, in), the bottleneck flattened frame by frame).

    python3 tools/python/forward_numpy.py CHECKPOINT SAMPLE

SAMPLE is a .safetensors file with x (batch, frames, channels), z (batch, ratios) and
output; prints the largest difference between NumPy's output and `output`.
"""
import json, struct, sys
import numpy as np


def load(path):
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8:8 + n])
    meta = header.pop("__metadata__", {})
    body = data[8 + n:]
    kinds = {"F32": np.float32, "F64": np.float64}
    tensors = {}
    for name, e in header.items():
        a, b = e["data_offsets"]
        tensors[name] = np.frombuffer(body[a:b], dtype=kinds[e["dtype"]]).reshape(e["shape"]).astype(np.float64)
    return tensors, meta


def conv(h, w, b):
    """h (batch, frames, in), w (out, in, k) -> (batch, frames, out)."""
    k = w.shape[2]
    pad = k // 2
    padded = np.pad(h, ((0, 0), (pad, pad), (0, 0)))
    frames = h.shape[1]
    out = np.zeros((h.shape[0], frames, w.shape[0]))
    for j in range(k):
        out += np.einsum("btc,oc->bto", padded[:, j:j + frames, :], w[:, :, j])
    return out + b


def forward(t, config, x, z):
    h = x
    for name in ("encoder.conv1", "encoder.conv2", "encoder.conv3"):
        h = np.maximum(conv(h, t[name + ".weight"], t[name + ".bias"]), 0)
        h = np.maximum(h[:, 0::2], h[:, 1::2])
    batch, frames, width = h.shape
    joined = np.concatenate([h.reshape(batch, frames * width), z], axis=1)
    d = joined @ t["latent.dense.weight"].T + t["latent.dense.bias"]
    h = np.where(d > 0, d, np.expm1(np.minimum(d, 0))).reshape(batch, frames, width)
    for name in ("decoder.conv1", "decoder.conv2", "decoder.conv3"):
        h = np.maximum(conv(h, t[name + ".weight"], t[name + ".bias"]), 0)
        h = np.repeat(h, 2, axis=1)
    return conv(h, t["decoder.conv4.weight"], t["decoder.conv4.bias"])


if __name__ == "__main__":
    weights, meta = load(sys.argv[1])
    sample, _ = load(sys.argv[2])
    config = json.loads(meta["config"])
    out = forward(weights, config, sample["x"], sample["z"])
    print(f"{np.abs(out - sample['output']).max():.3e} {np.abs(sample['output']).max():.3e}")
