#!/usr/bin/env python3
"""Another renderer's rays for `clustray bench --rays-file`: Mitsuba 3 (PyPI `mitsuba`,
`scalar_rgb`) shoots one camera ray per pixel at the bundled Cornell box, intersects it with its
own BVH, and at each hit spawns (with its own offsetting) a cosine-distributed bounce ray and a
shadow ray to a random point of the ceiling light; `write_rays.py` stores the three streams
(camera, bounce1 with prev_len = the camera ray's hit distance, shadow1).

Usage: python3 scripts/mitsuba_rays.py OUT.rays [--size 128] [--seed 1]
(scripts/peer_timing.sh installs Mitsuba in target/peer-venv: run it with that python.)
"""
import argparse
import os
import random
import sys
import tempfile

import mitsuba as mi

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.dont_write_bytecode = True  # no __pycache__ in scripts/
from mitsuba_scene import CORNELL_BOX as SCENE  # noqa: E402
from mitsuba_scene import split_obj  # noqa: E402
from write_rays import write_rays  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    mi.set_variant("scalar_rgb")
    rng = random.Random(a.seed)
    T = mi.ScalarTransform4f
    with tempfile.TemporaryDirectory() as tmp:
        files, _ = split_obj(SCENE, tmp)
        shapes = {n: {"type": "obj", "filename": f, "face_normals": True} for n, f in files.items()}
        scene = mi.load_dict({"type": "scene", **shapes})
    # The sidecar's camera, as clustray's bench would use it.
    eye, target, fov = [278.0, 273.0, -800.0], [278.0, 273.0, 0.0], 39.3
    sensor = mi.load_dict({
        "type": "perspective", "fov": fov, "fov_axis": "y",
        "to_world": T().look_at(origin=eye, target=target, up=[0, 1, 0]),
        "film": {"type": "hdrfilm", "width": a.size, "height": a.size},
    })
    camera, bounce, shadow = [], [], []
    for y in range(a.size):
        for x in range(a.size):
            uv = mi.Point2f((x + rng.random()) / a.size, (y + rng.random()) / a.size)
            ray, _ = sensor.sample_ray(0.0, 0.5, uv, mi.Point2f(0.5, 0.5))
            camera.append((*ray.o, *ray.d, 0.0, float("inf"), "camera"))
            si = scene.ray_intersect(ray)
            if not si.is_valid():
                continue
            n = si.n if sum(si.n[i] * ray.d[i] for i in range(3)) < 0 else -si.n
            local = mi.warp.square_to_cosine_hemisphere(mi.Point2f(rng.random(), rng.random()))
            d = mi.Frame3f(n).to_world(local)
            b = si.spawn_ray(d)
            bounce.append((*b.o, *b.d, 0.0, float("inf"), "bounce1", float(si.t)))
            light = mi.Point3f(rng.uniform(213, 343), 548.7, rng.uniform(227, 332))
            s = si.spawn_ray_to(light)
            if s.maxt > 0:
                shadow.append((*s.o, *s.d, 0.0, float(s.maxt), "shadow1", float(si.t)))
    write_rays(a.out, camera + bounce + shadow)
    print(f"wrote {len(camera)} camera, {len(bounce)} bounce1, {len(shadow)} shadow1 rays to {a.out}")


if __name__ == "__main__":
    main()
