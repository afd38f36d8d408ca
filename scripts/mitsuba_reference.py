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
import os
import sys

import mitsuba as mi

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.dont_write_bytecode = True  # no __pycache__ in scripts/
from mitsuba_scene import CORNELL_BOX as SCENE  # noqa: E402
from mitsuba_scene import diffuse, reference_args, render_reference  # noqa: E402


def main():
    mi.set_variant("scalar_rgb")
    a = reference_args().parse_args()
    render_reference(SCENE, a, lambda m: diffuse(m["Kd"]))


if __name__ == "__main__":
    main()
