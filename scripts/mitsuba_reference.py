#!/usr/bin/env python3
"""Renders the bundled Cornell box with Mitsuba 3 (PyPI `mitsuba`, CPU `scalar_rgb` variant) as an
independent reference for clustray's path tracer.

Mitsuba's OBJ loader ignores MTL files, so scripts/mitsuba_scene.py reads the OBJ and MTL and
writes one OBJ per material into a temp dir; each gets its own shape and BSDF (diffuse `Kd`,
area emitter `Ke` on the front side of the counter-clockwise winding, as clustray does).

Conventions matched to clustray: box pixel filter, pinhole camera with vertical fov from the
sidecar, Mitsuba `max_depth` = clustray `--max-depth` + 1 (Mitsuba counts the camera segment).

Usage: python3 scripts/mitsuba_reference.py [--spp 4096] [--size 64] [--max-depth 8] OUT.exr
"""
import argparse
import os
import sys
import tempfile

import mitsuba as mi

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # no __pycache__ in scripts/
from mitsuba_scene import CORNELL_BOX as SCENE  # noqa: E402
from mitsuba_scene import parse_mtl, scene_dict, sidecar, split_obj  # noqa: E402


def main():
    mi.set_variant("scalar_rgb")
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--max-depth", type=int, default=8)
    a = ap.parse_args()
    cam = sidecar(SCENE)["camera"]
    with tempfile.TemporaryDirectory() as tmp:
        files, mtl = split_obj(SCENE, tmp)
        mats = parse_mtl(mtl)
        scene = scene_dict(cam, a.size, a.size, a.spp, a.max_depth)
        for name, f in files.items():
            m = mats[name]
            shape = {
                "type": "obj",
                "filename": f,
                "face_normals": True,
                "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": m["Kd"]}},
            }
            if max(m["Ke"]) > 0:
                shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": m["Ke"]}}
            scene[name] = shape
        img = mi.render(mi.load_dict(scene))
        mi.util.write_bitmap(a.out, img)
    print("wrote", a.out)


if __name__ == "__main__":
    main()
