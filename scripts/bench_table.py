#!/usr/bin/env python3
"""The ladder and sweep tables of BENCHMARKS.md (Markdown) from `clustray bench --out` reports.

    scripts/bench_table.py bench/results/{cornell,bunny,conference,gen2m,gen4m}.json

One row per report and thread count. Ratios are against Embree `single` in random order of the
same run and thread count; "incl." charges the clustered run with its ordering.
"""
import json
import os
import sys

if len(sys.argv) < 2:
    sys.exit(__doc__)
print("| scene | triangles | rays | thr | Embree random Mrays/s | Embree clustered Mrays/s "
      "| clustered / random (trace) | incl. ordering | incoherent stream per cluster "
      "(trace / incl.) | ordering ns/ray | ordering % of trace | BVH single random / Embree "
      "random | BVH cluster, clustered, trace / incl. order / Embree random | BVH nodes/ray "
      "single → node fetches/ray cluster |")
print("|" + "---|" * 14)
for path in sys.argv[1:]:
    j = json.load(open(path))
    name = os.path.splitext(os.path.basename(path))[0]
    for thr in sorted({r["threads"] for r in j["results"]}):
        R = {(r["backend"], r["mode"], r["order"]): r
             for r in j["results"] if r["threads"] == thr}
        er, ec = R[("embree", "single", "random")], R[("embree", "single", "clustered")]
        ei = R[("embree", "incoherent-stream", "clustered")]
        bs, bc = R[("bvh", "single", "random")], R[("bvh", "cluster", "clustered")]
        print(f"| {name} | {j['triangles']:,} | {j['rays']:,} | {thr} "
              f"| {er['mrays_per_s']:.2f} | {ec['mrays_per_s']:.2f} "
              f"| {ec['ratio_trace_only']:.2f}x | {ec['ratio_vs_embree_random']:.2f}x "
              f"| {ei['ratio_trace_only']:.2f}x / {ei['ratio_vs_embree_random']:.2f}x "
              f"| {ec['order_ns_per_ray']:.0f} | {100 * ec['order_share']:.0f}% "
              f"| {bs['ratio_trace_only']:.2f}x "
              f"| {bc['ratio_trace_only']:.2f}x / {bc['ratio_vs_embree_random']:.2f}x "
              f"| {bs['nodes_per_ray']:.1f} → {bc['node_fetches_per_ray']:.2f} |")

# The sweep tables of every report that has them.
for path in sys.argv[1:]:
    j = json.load(open(path))
    for param in ("angle", "cells"):
        sw = [s for s in j.get("sweeps", []) if s["param"] == param]
        if not sw:
            continue
        head = "epsilon (deg)" if param == "angle" else "origin cells/axis"
        print(f"\n| {head} | clusters | mean size | ordering ns/ray | Embree single "
              "| Embree coherent stream | BVH cluster |")
        print("|" + "---|" * 7)
        for s in sw:
            R = {(r["backend"], r["mode"]): r for r in s["results"]}
            ratio = lambda k: f"{R[k]['ratio_vs_embree_random']:.2f}x" if k in R else "-"
            print(f"| {s['value']:g} | {s['clusters']} | {s['mean_cluster']:.1f} "
                  f"| {s['order_ns_per_ray']:.1f} | {ratio(('embree', 'single'))} "
                  f"| {ratio(('embree', 'coherent-stream'))} | {ratio(('bvh', 'cluster'))} |")
