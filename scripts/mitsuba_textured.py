#!/usr/bin/env python3
"""Renders scenes/cornell-textured.obj (scripts/make_textured_scene.py) with Mitsuba 3 as the
independent reference for clustray's textures and alpha cut-outs
(tests/data/reference/cornell-textured-mitsuba.exr, checked by tests/render_textured.rs).

scripts/mitsuba_scene.py reads the OBJ and MTL, as Mitsuba's OBJ loader ignores the MTL: one
OBJ per material (with its texture coordinates, read by Mitsuba's own OBJ loader), every BSDF
two-sided (clustray shades both sides), `map_Kd` as a bilinear, repeating `bitmap` (8-bit:
sRGB-decoded) that replaces `Kd`, `map_d` as a `mask` BSDF with the map as opacity (`raw`: not
sRGB-decoded), emitters as one-sided `area` lights on the winding's front. Camera, box filter
and `max_depth` as in scripts/mitsuba_reference.py (both from mitsuba_scene.scene_dict).

Usage: python3 scripts/mitsuba_textured.py [--spp 4096] [--size 64] [--max-depth 8]
           [--variant scalar_rgb] OUT.exr
"""
import os
import sys

import mitsuba as mi

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # no __pycache__ in scripts/
from mitsuba_scene import CORNELL_TEXTURED as SCENE  # noqa: E402
from mitsuba_scene import reference_args, render_reference  # noqa: E402


def bsdf(m):
    """The material `m`'s two-sided Lambert BSDF: `map_Kd` (bilinear, repeating) or `Kd` as
    reflectance, under a `mask` of opacity `map_d` where it has one."""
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
    return bsdf


def main():
    ap = reference_args()
    ap.add_argument("--variant", default="scalar_rgb")
    a = ap.parse_args()
    mi.set_variant(a.variant)
    render_reference(SCENE, a, bsdf, texcoords=True)


if __name__ == "__main__":
    main()
