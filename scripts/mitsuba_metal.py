#!/usr/bin/env python3
"""Renders scenes/cornell-metal.obj (the Cornell box with rough white metal blocks) with Mitsuba 3
as the independent reference for clustray's GGX conductor
(tests/data/reference/cornell-metal-mitsuba.exr, checked by tests/render_reference.rs).

The metals (MTL `Pm 1`, roughness `Pr`, base colour `Kd 1 1 1`) are Mitsuba's `roughconductor`
with the GGX distribution of alpha `Pr^2`, visible-normal sampling and material "none" (a
Fresnel of 1 at every angle: what glTF's Schlick conductor of white base colour is). The one
model difference left: Mitsuba's Smith masking is the separable product G1(wi) G1(wo), clustray's
the height-correlated form (slightly brighter at grazing pairs). Everything else as
scripts/mitsuba_reference.py (scripts/mitsuba_scene.py).

Usage: python3 scripts/mitsuba_metal.py [--spp 4096] [--size 64] [--max-depth 8] OUT.exr
"""
import os
import sys

import mitsuba as mi

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # no __pycache__ in scripts/
from mitsuba_scene import CORNELL_METAL as SCENE  # noqa: E402
from mitsuba_scene import diffuse, reference_args, render_reference  # noqa: E402


def bsdf(m):
    """A GGX conductor for a metal (`Pm` 1), else Lambert `Kd`."""
    if m.get("Pm", 0.0) >= 1.0:
        return {
            "type": "roughconductor",
            "distribution": "ggx",
            "alpha": m.get("Pr", 0.5) ** 2,
            "material": "none",
            "specular_reflectance": {"type": "rgb", "value": m["Kd"]},
            "sample_visible": True,
        }
    return diffuse(m["Kd"])


def main():
    mi.set_variant("scalar_rgb")
    a = reference_args().parse_args()
    render_reference(SCENE, a, bsdf)


if __name__ == "__main__":
    main()
