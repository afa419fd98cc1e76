#!/usr/bin/env python3
"""Independent oracle for tandem-hull: the convex hull of a point file by qhull (scipy).

Usage: qhull_oracle.py POINTS.f64 [POINTS.f64 ...]
Each file holds little-endian f64 triples. Prints one JSON object per file, one per line:
{"vertices": [input indices, ascending], "volume": float, "faces": int}
"""
import json
import sys

try:
    import numpy as np
    from scipy.spatial import ConvexHull
except ImportError as e:  # the Rust test turns this into a failure with this message
    print(f"qhull_oracle: scipy/numpy missing ({e}); install with 'pip install scipy numpy'",
          file=sys.stderr)
    sys.exit(3)

for path in sys.argv[1:]:
    pts = np.fromfile(path, dtype="<f8").reshape(-1, 3)
    h = ConvexHull(pts)
    print(json.dumps({
        "vertices": sorted(int(v) for v in h.vertices),
        "volume": float(h.volume),
        "faces": int(len(h.simplices)),
    }))
