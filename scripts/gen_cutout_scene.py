#!/usr/bin/env python3
"""Writes an alpha-tested benchmark scene: N leaf cards (quads with an elliptic leaf cut out
of a 64x64 TGA by `map_d`) scattered over a floor, under a constant sky.

    scripts/gen_cutout_scene.py OUT_DIR [CARDS] [SEED]

OUT_DIR/cards.obj uses the cut-out material; OUT_DIR/cards-opaque.obj is the same geometry
with a material without `map_d` (the same scene with no filter), for A/B runs.
"""
import math
import os
import random
import struct
import sys


def leaf_tga(path, n=64):
    # Uncompressed 32-bit TGA, rows from the top (descriptor bit 5), BGRA.
    px = bytearray()
    for y in range(n):
        for x in range(n):
            u, v = (x + 0.5) / n * 2 - 1, (y + 0.5) / n * 2 - 1
            inside = (u / 0.55) ** 2 + (v / 0.95) ** 2 <= 1.0
            px += bytes((40, 140, 60, 255 if inside else 0))
    head = struct.pack("<BBBHHBHHHHBB", 0, 0, 2, 0, 0, 0, 0, 0, n, n, 32, 0x28)
    with open(path, "wb") as f:
        f.write(head + px)


def main():
    out = sys.argv[1]
    cards = int(sys.argv[2]) if len(sys.argv) > 2 else 50000
    rng = random.Random(int(sys.argv[3]) if len(sys.argv) > 3 else 1)
    os.makedirs(out, exist_ok=True)
    leaf_tga(os.path.join(out, "leaf.tga"))
    with open(os.path.join(out, "cards.mtl"), "w") as f:
        f.write("newmtl leaf\nKd 0.3 0.6 0.25\nmap_d leaf.tga\nnewmtl ground\nKd 0.5 0.45 0.4\n")
    with open(os.path.join(out, "cards-opaque.mtl"), "w") as f:
        f.write("newmtl leaf\nKd 0.3 0.6 0.25\nnewmtl ground\nKd 0.5 0.45 0.4\n")
    body = ["v -1 0 -1\nv 11 0 -1\nv 11 0 11\nv -1 0 11\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n",
            "usemtl ground\nf 1/1 4/4 3/3 2/2\nusemtl leaf\n"]
    for i in range(cards):
        c = (rng.uniform(0, 10), rng.uniform(0.2, 4), rng.uniform(0, 10))
        s = rng.uniform(0.15, 0.35)
        # A random orthonormal frame (a, b) spanning the card.
        th, ph = rng.uniform(0, 2 * math.pi), math.acos(rng.uniform(-1, 1))
        nrm = (math.sin(ph) * math.cos(th), math.sin(ph) * math.sin(th), math.cos(ph))
        t = (0.0, 1.0, 0.0) if abs(nrm[1]) < 0.9 else (1.0, 0.0, 0.0)
        a = (nrm[1] * t[2] - nrm[2] * t[1], nrm[2] * t[0] - nrm[0] * t[2], nrm[0] * t[1] - nrm[1] * t[0])
        la = math.sqrt(sum(x * x for x in a))
        a = tuple(x / la for x in a)
        b = (nrm[1] * a[2] - nrm[2] * a[1], nrm[2] * a[0] - nrm[0] * a[2], nrm[0] * a[1] - nrm[1] * a[0])
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = [c[k] + s * (su * a[k] + sv * 2 * b[k]) for k in range(3)]
            body.append("v %.5f %.5f %.5f\n" % tuple(p))
        k = 5 + 4 * i
        body.append("f %d/1 %d/2 %d/3 %d/4\n" % (k, k + 1, k + 2, k + 3))
    text = "".join(body)
    for name, mtl in (("cards", "cards.mtl"), ("cards-opaque", "cards-opaque.mtl")):
        with open(os.path.join(out, name + ".obj"), "w") as f:
            f.write("mtllib %s\n" % mtl + text)
        with open(os.path.join(out, name + ".toml"), "w") as f:
            f.write("width = 640\nheight = 480\nenvironment = [1.0, 1.0, 1.0]\n[camera]\n"
                    "position = [5.0, 2.0, -3.0]\ntarget = [5.0, 1.5, 5.0]\nup = [0.0, 1.0, 0.0]\nfov = 60.0\n")


if __name__ == "__main__":
    main()
