"""A dataset folder as a NumPy user opens it: every array with numpy.load, memory-mapped so
that a dataset larger than memory opens too. X holds each source window once; X_index gives
each row of Y, Z, F and split its row of X; real_frames (format 3) how many of the row's
frames are motion (a short clip's window ends on its last pose, held: mask those out).

    python3 tools/python/dataset_numpy.py DATASET

Prints, as JSON, the shapes and, for the first and the last row, the sums of its X (through
the index), Y and F, its ratios and its real frames: what a test compares with its own
reading.
"""
import json, sys
import numpy as np

folder = sys.argv[1]
load = lambda name: np.load(f"{folder}/{name}", mmap_mode="r")
X, Y, Z, F, split = (load(n) for n in ["X.npy", "Y.npy", "Z.npy", "F.npy", "split.npy"])
X_index = load("X_index.npy")
real_frames = load("real_frames.npy")
assert real_frames.shape == (Y.shape[0],) and 1 <= real_frames.min() and real_frames.max() <= Y.shape[1]
stats = {n: load(f"{n}.npy") for n in ["X_mean", "X_std", "Y_mean", "Y_std"]}
assert X_index.shape == (Y.shape[0],) and X_index.max() < X.shape[0]
assert Z.shape == (Y.shape[0], 5) and F.shape == Y.shape[:2] + (4,) and split.shape == (Y.shape[0],)
rows = {}
for row in [0, Y.shape[0] - 1]:
    x = X[X_index[row]]  # this row's source window
    rows[str(row)] = {
        "x_sum": float(np.sum(x, dtype=np.float64)),
        "y_sum": float(np.sum(Y[row], dtype=np.float64)),
        "f_sum": int(np.sum(F[row])),
        "z": [float(v) for v in Z[row]],
        "real_frames": int(real_frames[row]),
    }
# The training split standardized, as a trainer would feed it (first 8 rows).
training = np.flatnonzero(split == 0)[:8]
standardized = (X[X_index[training]] - stats["X_mean"]) / stats["X_std"]
print(json.dumps({
    "x_shape": list(X.shape),
    "y_shape": list(Y.shape),
    "standardized_shape": list(standardized.shape),
    "rows": rows,
}))
