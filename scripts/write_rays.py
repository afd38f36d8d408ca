#!/usr/bin/env python3
"""Writes rays in clustray's ray stream format (binary, version 1; README "Ray stream files"),
for `clustray bench SCENE --rays-file FILE`. Standard library only.

    from write_rays import write_rays
    write_rays("rays.bin", [(ox, oy, oz, dx, dy, dz, tnear, tfar, "bounce1", prev_len), ...])

Each ray: origin, direction, tnear, tfar, then optionally a label ("camera", "bounceN",
"shadowN" or None) and prev_len (length of the path segment ending at the origin, nan = unknown).
"""
import struct

def write_rays(path, rays):
    kinds = {"camera": 1, "bounce": 2, "shadow": 3}
    def label(s):  # -> (kind, depth) bytes of the label column
        name = (s or "").rstrip("0123456789")
        return (kinds.get(name, 0), int(s[len(name):] or 0) if s else 0)
    rays = [tuple(r) + (None, float("nan"))[len(r) - 8:] for r in rays]
    with open(path + ".tmp", "wb") as f:  # written whole, then renamed
        f.write(b"CLRAYSTR" + struct.pack("<IIQII", 1, 3, len(rays), 40, 0))
        for ox, oy, oz, dx, dy, dz, tn, tf, lab, prev in rays:
            f.write(struct.pack("<8f2BHf", ox, oy, oz, tn, dx, dy, dz, tf, *label(lab), 0, prev))
    __import__("os").replace(path + ".tmp", path)
