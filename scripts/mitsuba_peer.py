#!/usr/bin/env python3
"""Helper of scripts/peer_timing.sh: renders a scene with Mitsuba 3, times commands, compares
images and writes the report.

Subcommands:
  render SCENE.obj OUT.exr --variant V --spp N --max-depth D --rr-depth R --threads T
      Renders SCENE (OBJ + MTL + the clustray sidecar SCENE.toml beside it: camera, size,
      environment) with Mitsuba's `path` integrator and prints one JSON line with the in-process
      times (import, scene load, render). Run it in a fresh process per render, so that the
      variant's start-up (for `llvm_ad_rgb`: the LLVM JIT compile) is part of what is timed.
  time JSON LOG -- CMD...
      Runs CMD, its stdout and stderr to LOG, and writes wall seconds and the CPU seconds
      (user + sys of CMD and every process it waited for) to JSON. Imports nothing heavy.
  compare REF.exr OTHER.exr [--block 16]
      Ratio OTHER/REF of the mean RGB of each block; prints its median and 5/95 percentiles.
  report RUNS_DIR --out FILE.json
      Medians of every tool's runs, the table, the image checks; exit status 1 when an image
      disagrees.

Scene conversion (Mitsuba's OBJ loader ignores MTL files): the OBJ is split per material
(scripts/mitsuba_scene.py), each part a shape with a two-sided Lambert BSDF from `Kd` and,
where `Ke` > 0, a one-sided area emitter on the side its counter-clockwise winding faces, as
clustray does. Conventions matched to clustray: box pixel filter, pinhole camera with vertical
fov, black environment (no Mitsuba emitter), Mitsuba `max_depth` = clustray `--max-depth` + 1
(Mitsuba counts the camera segment as a depth), and the same `rr_depth`: both apply Russian
roulette to the continuation out of scattering event k when k >= rr_depth.
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))


# ---------------------------------------------------------------- render


def cmd_render(a):
    t0 = time.perf_counter()
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(a.variant)
    # Dr.Jit's pool counts the calling thread: N threads = N - 1 workers + the caller. Mitsuba's
    # scalar renderer and the LLVM kernels both run on it.
    dr.set_thread_count(a.threads)
    sys.path.insert(0, HERE)
    sys.dont_write_bytecode = True  # no __pycache__ in scripts/
    from mitsuba_scene import add_shapes, diffuse, parse_mtl, scene_dict, sidecar, split_obj

    t_import = time.perf_counter() - t0

    side = sidecar(a.scene)
    cam = side["camera"]
    env = side.get("environment", [0.0, 0.0, 0.0])
    if max(env) > 0:
        sys.exit(f"{a.scene}: only a black environment is converted, sidecar has {env}")
    t1 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        files, mtl = split_obj(a.scene, tmp)
        mats = parse_mtl(mtl)
        scene = scene_dict(
            cam, side["width"], side["height"], a.spp, a.max_depth, rr_depth=a.rr_depth
        )
        add_shapes(scene, files, mats, lambda m: {"type": "twosided", "bsdf": diffuse(m["Kd"])})
        loaded = mi.load_dict(scene)
    t_load = time.perf_counter() - t1

    t2 = time.perf_counter()
    img = mi.render(loaded)
    dr.eval(img)
    dr.sync_thread()
    t_render = time.perf_counter() - t2
    threads = dr.thread_count()
    # Mitsuba's EXR writer runs OpenEXR's tasks on the same pool and deadlocks on a pool of one
    # thread (Mitsuba 3.9.1, seen with both variants): write with two.
    dr.set_thread_count(max(2, a.threads))
    mi.util.write_bitmap(a.out, img)
    print(
        json.dumps(
            {
                "variant": a.variant,
                "threads": threads,
                "import_s": t_import,
                "load_s": t_load,
                "render_s": t_render,
            }
        )
    )


# ---------------------------------------------------------------- time


def cmd_time(a):
    cmd = a.cmd[1:] if a.cmd and a.cmd[0] == "--" else a.cmd
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    with open(a.log, "w") as log:
        rc = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    user = after.ru_utime - before.ru_utime
    sys_ = after.ru_stime - before.ru_stime
    rec = {"cmd": cmd, "rc": rc, "wall_s": wall, "user_s": user, "sys_s": sys_, "cpu_s": user + sys_}
    with open(a.json, "w") as f:
        json.dump(rec, f)
    print(f"wall {wall:.2f} s, CPU {user + sys_:.2f} s (user {user:.2f}, sys {sys_:.2f})")
    sys.exit(rc)


# ---------------------------------------------------------------- compare


def read_rgb(path):
    """(width, height, [r, g, b, r, g, b, ...]) of an EXR's default R,G,B layer."""
    import mitsuba as mi

    if not mi.variant():
        mi.set_variant("scalar_rgb")
    bmp = mi.Bitmap(path)
    if bmp.channel_count() != 3:
        parts = dict(bmp.split())
        if "<root>" in parts:
            bmp = parts["<root>"]
        else:
            sys.exit(f"{path}: no R,G,B layer among {sorted(parts)}")
    bmp = bmp.convert(mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.Float32, srgb_gamma=False)
    w, h = bmp.size()
    flat = list(mi.TensorXf(bmp).array)
    if len(flat) != w * h * 3:
        sys.exit(f"{path}: expected {w * h * 3} values, read {len(flat)}")
    return w, h, flat


def percentile(xs, p):
    s = sorted(xs)
    k = (len(s) - 1) * p / 100.0
    lo = int(k)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (k - lo)


def block_ratios(ref_path, other_path, block):
    w, h, ref = read_rgb(ref_path)
    w2, h2, oth = read_rgb(other_path)
    if (w, h) != (w2, h2):
        sys.exit(f"{other_path}: {w2}x{h2}, but {ref_path} is {w}x{h}")
    ratios = []
    for by in range(0, h - block + 1, block):
        for bx in range(0, w - block + 1, block):
            sr = so = 0.0
            for y in range(by, by + block):
                row = 3 * (y * w + bx)
                sr += sum(ref[row : row + 3 * block])
                so += sum(oth[row : row + 3 * block])
            if sr > 0:
                ratios.append(so / sr)
    mean_ref = sum(ref) / len(ref)
    mean_oth = sum(oth) / len(oth)
    return {
        "reference": ref_path,
        "image": other_path,
        "block": block,
        "blocks": len(ratios),
        "median": statistics.median(ratios),
        "p05": percentile(ratios, 5),
        "p95": percentile(ratios, 95),
        "mean_ratio": mean_oth / mean_ref if mean_ref > 0 else float("nan"),
    }


def cmd_compare(a):
    print(json.dumps(block_ratios(a.ref, a.other, a.block), indent=1))


# ---------------------------------------------------------------- report


def clustray_render_s(log):
    """The render seconds of clustray's summary line `...: X.XX s, N rays, ...`."""
    for line in open(log):
        if line.startswith("rendered ") and " s, " in line:
            return float(line.split(": ")[-1].split(" s, ")[0])
    return None


def cmd_report(a):
    meta = json.load(open(os.path.join(a.runs, "meta.json")))
    runs = {}
    for name in sorted(os.listdir(a.runs)):
        if not name.endswith(".time.json"):
            continue
        tool, rep = name[: -len(".time.json")].rsplit(".", 1)
        rec = json.load(open(os.path.join(a.runs, name)))
        log = os.path.join(a.runs, f"{tool}.{rep}.log")
        if rec["rc"] != 0:
            sys.exit(f"{tool} rep {rep} failed (exit {rec['rc']}); see {log}")
        if tool.startswith("clustray"):
            rec["render_s"] = clustray_render_s(log)
        else:
            inner = [json.loads(l) for l in open(log) if l.startswith("{")]
            rec.update({k: v for k, v in inner[-1].items() if k.endswith("_s")} if inner else {})
        runs.setdefault(tool, []).append(rec)
    base = meta["baseline"]
    if base not in runs:
        sys.exit(f"no runs of the baseline {base} in {a.runs}")

    def med(tool, key):
        xs = [r[key] for r in runs[tool] if r.get(key) is not None]
        return statistics.median(xs) if xs else None

    base_cpu = med(base, "cpu_s")
    rows = []
    for tool in meta["tools"]:
        if tool not in runs:
            continue
        rows.append(
            {
                "tool": tool,
                "label": meta["labels"][tool],
                "reps": len(runs[tool]),
                "wall_s": med(tool, "wall_s"),
                "cpu_s": med(tool, "cpu_s"),
                "cpu_vs_clustray": med(tool, "cpu_s") / base_cpu,
                "render_s": med(tool, "render_s"),
                "runs": runs[tool],
            }
        )

    checks = []
    ok = True
    ref = os.path.join(a.runs, f"{base}.exr")
    for tool in meta["tools"]:
        exr = os.path.join(a.runs, f"{tool}.exr")
        if tool == base or not os.path.exists(exr):
            continue
        c = block_ratios(ref, exr, a.block)
        c["tool"] = tool
        c["agrees"] = abs(c["median"] - 1.0) <= a.tolerance
        ok &= c["agrees"]
        checks.append(c)

    out = {
        "meta": meta,
        "loadavg_before": meta.get("loadavg_before"),
        "loadavg_after": open("/proc/loadavg").read().split()[:3],
        "tolerance": a.tolerance,
        "rows": rows,
        "image_checks": checks,
        "images_agree": ok,
    }
    tmp = a.out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(out, f, indent=1)
    os.replace(tmp, a.out)

    def fmt(x, spec):
        return format(x, spec) if x is not None else "-"

    print(
        f"\n{meta['size']}x{meta['size']}, {meta['spp']} spp, clustray --max-depth "
        f"{meta['max_depth']} (Mitsuba max_depth {meta['max_depth'] + 1}), rr_depth "
        f"{meta['rr_depth']}, {meta['threads']} thread(s), medians of {meta['reps']} runs"
    )
    print(f"{'tool':44} {'wall s':>8} {'CPU s':>8} {'CPU vs clustray':>16} {'render s':>9}")
    for r in rows:
        print(
            f"{r['label']:44} {r['wall_s']:8.2f} {r['cpu_s']:8.2f} "
            f"{r['cpu_vs_clustray']:15.2f}x {fmt(r['render_s'], '9.2f')}"
        )
    print(
        "wall s, CPU s: the whole process (start-up, scene load, render, image output).\n"
        "render s: clustray's summary (scene load excluded); Mitsuba's mi.render until the\n"
        "image is evaluated (JIT compile included; Python import and scene load excluded)"
    )
    print(f"\nimages vs {meta['labels'][base]} ({a.block}x{a.block}-block ratio of mean RGB):")
    for c in checks:
        print(
            f"  {meta['labels'][c['tool']]:42} median {c['median']:.4f}  p05 {c['p05']:.4f}  "
            f"p95 {c['p95']:.4f}  image mean {c['mean_ratio']:.4f}  "
            f"{'ok' if c['agrees'] else 'DISAGREES'}"
        )
    print(f"load average before {meta.get('loadavg_before')}, after {out['loadavg_after']}")
    print(f"wrote {a.out}")
    sys.exit(0 if ok else 1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("render")
    r.add_argument("scene")
    r.add_argument("out")
    r.add_argument("--variant", default="scalar_rgb")
    r.add_argument("--spp", type=int, default=64)
    r.add_argument("--max-depth", type=int, default=12, help="clustray's: scattering events")
    r.add_argument("--rr-depth", type=int, default=3)
    r.add_argument("--threads", type=int, default=os.cpu_count())
    r.set_defaults(fn=cmd_render)
    t = sub.add_parser("time")
    t.add_argument("json")
    t.add_argument("log")
    t.add_argument("cmd", nargs=argparse.REMAINDER)
    t.set_defaults(fn=cmd_time)
    c = sub.add_parser("compare")
    c.add_argument("ref")
    c.add_argument("other")
    c.add_argument("--block", type=int, default=16)
    c.set_defaults(fn=cmd_compare)
    p = sub.add_parser("report")
    p.add_argument("runs")
    p.add_argument("--out", required=True)
    p.add_argument("--block", type=int, default=16)
    p.add_argument("--tolerance", type=float, default=0.02)
    p.set_defaults(fn=cmd_report)
    a = ap.parse_args()
    a.fn(a)


if __name__ == "__main__":
    main()
