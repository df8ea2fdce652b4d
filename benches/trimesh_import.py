#!/usr/bin/env python3
"""The comparison for `cargo bench --bench foundation`: trimesh.load of the same STL.

Needs `pip install trimesh numpy`. Usage: python3 benches/trimesh_import.py target/bench/rib.stl
"""
import resource
import statistics
import sys
import time

import trimesh

path = sys.argv[1]
times = []
for _ in range(3):
    t = time.perf_counter()
    m = trimesh.load(path)  # merges vertices, like relic's welding
    times.append(time.perf_counter() - t)
print(f"trimesh {trimesh.__version__}: {len(m.vertices)} vertices, {len(m.faces)} faces")
print(f"trimesh.load median {statistics.median(times):.3f} s over {len(times)} runs")
print(f"peak resident memory {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
