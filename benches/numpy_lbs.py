#!/usr/bin/env python3
"""The comparison for `cargo bench --bench retro`: a vectorised NumPy linear blend skinning of
the same size (1,000,000 vertices, 6 segments, 26 % of the vertices blended between two).

Needs `pip install numpy`. Usage: python3 benches/numpy_lbs.py [VERTICES]
"""
import statistics
import sys
import time

import numpy as np

n = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
rng = np.random.default_rng(1)
verts = rng.uniform(-60, 60, size=(n, 3)).astype(np.float32)
seg = rng.integers(0, 6, size=n)
blend = rng.random(n) < 0.261
other = (seg + 1) % 6
w1 = np.where(blend, rng.uniform(0.5, 1.0, n), 1.0).astype(np.float32)
mats = []
for k in range(6):
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    t = 0.1 * k
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R = np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K
    M = np.eye(4, dtype=np.float32)
    M[:3, :3] = R
    M[:3, 3] = rng.uniform(-2, 2, 3)
    mats.append(M)
mats = np.stack(mats)

# The per-segment (index, weight) lists, as a vertex-group layout gives them.
groups = []
for k in range(6):
    i1 = np.nonzero(seg == k)[0]
    i2 = np.nonzero(blend & (other == k))[0]
    idx = np.concatenate([i1, i2])
    w = np.concatenate([w1[i1], (1.0 - w1[i2])]).astype(np.float32)
    groups.append((idx, w))


def lbs():
    out = np.zeros_like(verts)
    total = np.zeros(n, dtype=np.float32)
    for k, (idx, w) in enumerate(groups):
        M = mats[k]
        p = verts[idx]
        moved = p @ M[:3, :3].T + M[:3, 3]
        out[idx] += moved * w[:, None]  # indices are unique within a group
        total[idx] += w
    return out / total[:, None]


times = []
for _ in range(7):
    t = time.perf_counter()
    lbs()
    times.append(time.perf_counter() - t)
print(f"numpy {np.__version__}: LBS of {n} vertices, 6 segments, 26% blended: median {statistics.median(times) * 1e3:.1f} ms over {len(times)} runs")
