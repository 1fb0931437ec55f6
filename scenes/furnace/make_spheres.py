#!/usr/bin/env python3
"""Writes the furnace meshes: room.obj (unit sphere, normals inward) and ball.obj (outward).
Run from this folder: python3 make_spheres.py [rings]   (the committed files use 24 rings)."""
import math
import sys


def sphere(path, rings, inward):
    seg = 2 * rings
    out = ["# unit UV sphere, %d rings, normals %s (scenes/furnace/make_spheres.py)" % (rings, "inward" if inward else "outward")]
    norms, uvs = [], []
    for i in range(rings + 1):
        for j in range(seg + 1):
            th, ph = math.pi * i / rings, 2 * math.pi * j / seg
            n = (math.sin(th) * math.cos(ph), math.cos(th), math.sin(th) * math.sin(ph))
            out.append("v %.7f %.7f %.7f" % n)
            s = -1 if inward else 1
            norms.append("vn %.7f %.7f %.7f" % tuple(s * c for c in n))
            uvs.append("vt %.7f %.7f" % (j / seg, 1 - i / rings))
    out += norms + uvs
    idx = lambda i, j: i * (seg + 1) + j + 1
    for i in range(rings):
        for j in range(seg):
            tris = []
            if i > 0:
                tris.append((idx(i, j), idx(i + 1, j), idx(i, j + 1)))
            if i < rings - 1:
                tris.append((idx(i, j + 1), idx(i + 1, j), idx(i + 1, j + 1)))
            for t in tris:
                out.append("f " + " ".join("%d/%d/%d" % (k, k, k) for k in t))
    with open(path, "w") as f:
        f.write("\n".join(out) + "\n")


rings = int(sys.argv[1]) if len(sys.argv) > 1 else 24
sphere("room.obj", rings, True)
sphere("ball.obj", rings, False)
