#!/usr/bin/env python3
"""Medians (and ranges) over repeated `clustray bench --out` reports of one scene.

    scripts/bench_medians.py bench/results/repeats/5136e5c-gen2m-*.json

Per thread count: BVH single random and BVH cluster (clustered) against Embree single random
of the same run (tracing only and including ordering), node fetches of the cluster walk over
the single-ray node visits, and Embree clustered over random.
"""
import json
import statistics as st
import sys

runs = [json.load(open(p)) for p in sys.argv[1:]]
if not runs:
    sys.exit(__doc__)
for thr in sorted({r["threads"] for r in runs[0]["results"]}):
    cols = []
    for j in runs:
        R = {(r["backend"], r["mode"], r["order"]): r for r in j["results"] if r["threads"] == thr}
        bs, bc = R[("bvh", "single", "random")], R[("bvh", "cluster", "clustered")]
        cols.append((
            bs["ratio_trace_only"],
            bc["ratio_trace_only"],
            bc["ratio_vs_embree_random"],
            bc["node_fetches_per_ray"] / bs["nodes_per_ray"],
            R[("embree", "single", "clustered")]["ratio_trace_only"],
        ))
    names = ["bvh single random", "bvh cluster clustered", "incl. ordering",
             "fetches / single visits", "embree clustered / random"]
    cells = [f"{n} {st.median(c):.2f} ({min(c):.2f}-{max(c):.2f})"
             for n, c in zip(names, zip(*cols))]
    print(f"{runs[0]['scene']} {thr} thr, {len(runs)} runs: " + " | ".join(cells))
