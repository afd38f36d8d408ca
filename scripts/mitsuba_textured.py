#!/usr/bin/env python3
"""Renders scenes/cornell-textured.obj (scripts/make_textured_scene.py) with Mitsuba 3 as the
independent reference for clustray's textures and alpha cut-outs
(tests/data/reference/cornell-textured-mitsuba.exr, checked by tests/render_textured.rs).

The MTL is read here, as Mitsuba's OBJ loader ignores it: one OBJ per material (with its
texture coordinates, read by Mitsuba's own OBJ loader), every BSDF two-sided (clustray shades
both sides), `map_Kd` as a bilinear, repeating `bitmap` (8-bit: sRGB-decoded) that replaces
`Kd`, `map_d` as a `mask` BSDF with the map as opacity (`raw`: not sRGB-decoded), emitters as
one-sided `area` lights on the winding's front. Camera, box filter and `max_depth` as in
scripts/mitsuba_reference.py.

Usage: python3 scripts/mitsuba_textured.py [--spp 4096] [--size 64] [--max-depth 8]
           [--variant scalar_rgb] OUT.exr
"""
import argparse
import os
import tempfile
import tomllib

import mitsuba as mi

HERE = os.path.dirname(os.path.abspath(__file__))
SCENE = os.path.join(HERE, "..", "scenes", "cornell-textured.obj")


def parse_mtl(path):
    mats, cur = {}, None
    for line in open(path):
        p = line.split("#")[0].split()
        if not p:
            continue
        if p[0] == "newmtl":
            cur = p[1]
            mats[cur] = {"Kd": [0.5] * 3, "Ke": [0.0] * 3}
        elif p[0] in ("Kd", "Ke") and cur:
            mats[cur][p[0]] = [float(x) for x in p[1:4]]
        elif p[0] in ("map_Kd", "map_d") and cur:
            mats[cur][p[0]] = os.path.join(os.path.dirname(path), p[-1])
    return mats


def split_obj(path, out_dir):
    """One OBJ per material, faces fanned into triangles, texture coordinates kept."""
    verts, uvs, faces, mtllib, cur = [], [], {}, None, None
    for line in open(path):
        p = line.split("#")[0].split()
        if not p:
            continue
        if p[0] == "v":
            verts.append(tuple(float(x) for x in p[1:4]))
        elif p[0] == "vt":
            uvs.append(tuple(float(x) for x in p[1:3]))
        elif p[0] == "mtllib":
            mtllib = p[1]
        elif p[0] == "usemtl":
            cur = p[1]
        elif p[0] == "f":
            corners = []
            for t in p[1:]:
                s = t.split("/")
                corners.append((int(s[0]) - 1, int(s[1]) - 1 if len(s) > 1 and s[1] else None))
            for k in range(1, len(corners) - 1):
                faces.setdefault(cur, []).append((corners[0], corners[k], corners[k + 1]))
    files = {}
    for mat, tris in faces.items():
        f = os.path.join(out_dir, f"{mat}.obj")
        textured = all(c[1] is not None for t in tris for c in t)
        with open(f, "w") as o:
            for t in tris:
                for vi, ti in t:
                    o.write("v %r %r %r\n" % verts[vi])
                    if textured:
                        o.write("vt %r %r\n" % uvs[ti])
            for n in range(len(tris)):
                a, b, c = 3 * n + 1, 3 * n + 2, 3 * n + 3
                if textured:
                    o.write("f %d/%d %d/%d %d/%d\n" % (a, a, b, b, c, c))
                else:
                    o.write("f %d %d %d\n" % (a, b, c))
        files[mat] = f
    return files, os.path.join(os.path.dirname(path), mtllib)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--max-depth", type=int, default=8)
    ap.add_argument("--variant", default="scalar_rgb")
    a = ap.parse_args()
    mi.set_variant(a.variant)
    T = mi.ScalarTransform4f
    side = tomllib.load(open(SCENE[:-4] + ".toml", "rb"))
    cam = side["camera"]
    with tempfile.TemporaryDirectory() as tmp:
        files, mtl = split_obj(SCENE, tmp)
        mats = parse_mtl(mtl)
        scene = {
            "type": "scene",
            "integrator": {"type": "path", "max_depth": a.max_depth + 1},
            "sensor": {
                "type": "perspective",
                "fov": cam["fov"],
                "fov_axis": "y",
                "to_world": T().look_at(origin=cam["position"], target=cam["target"], up=cam["up"]),
                "film": {
                    "type": "hdrfilm",
                    "width": a.size,
                    "height": a.size,
                    "rfilter": {"type": "box"},
                    "pixel_format": "rgb",
                },
                "sampler": {"type": "independent", "sample_count": a.spp},
            },
        }
        for name, f in files.items():
            m = mats[name]
            if "map_Kd" in m:
                reflectance = {
                    "type": "bitmap",
                    "filename": m["map_Kd"],
                    "filter_type": "bilinear",
                    "wrap_mode": "repeat",
                }
            else:
                reflectance = {"type": "rgb", "value": m["Kd"]}
            bsdf = {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": reflectance}}
            if "map_d" in m:
                bsdf = {
                    "type": "mask",
                    "opacity": {
                        "type": "bitmap",
                        "filename": m["map_d"],
                        "raw": True,
                        "filter_type": "bilinear",
                        "wrap_mode": "repeat",
                    },
                    "bsdf": bsdf,
                }
            shape = {"type": "obj", "filename": f, "face_normals": True, "bsdf": bsdf}
            if max(m["Ke"]) > 0:
                shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": m["Ke"]}}
            scene[name] = shape
        img = mi.render(mi.load_dict(scene))
        mi.util.write_bitmap(a.out, img)
    print("wrote", a.out)


if __name__ == "__main__":
    main()
