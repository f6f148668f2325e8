#!/usr/bin/env python3
"""Splits every third face of an OBJ mesh at its centroid (one face becomes three), for a
mesh size between those midpoint subdivision gives: the shared human 0000 ×16 faces
(`csd bench ../shared/data/humans/0000.obj --subdivide 2 --write DIR`, 320,002 vertices)
becomes 533,336 vertices of the same surface.

    python3 bench/centroid_split.py IN.obj OUT.obj

A benchmark input generator only; not part of csd.
"""
import sys


def main(src, dst):
    vertices, faces = [], []
    with open(src) as f:
        for line in f:
            if line.startswith("v "):
                vertices.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                faces.append([int(t.split("/")[0]) for t in line.split()[1:4]])
    out = []
    for i, (a, b, c) in enumerate(faces):
        if i % 3 == 0:
            p = [(vertices[a - 1][d] + vertices[b - 1][d] + vertices[c - 1][d]) / 3 for d in range(3)]
            vertices.append(p)
            m = len(vertices)
            out += [(a, b, m), (b, c, m), (c, a, m)]
        else:
            out.append((a, b, c))
    with open(dst, "w") as o:
        for v in vertices:
            o.write("v %.17g %.17g %.17g\n" % tuple(v))
        for f in out:
            o.write("f %d %d %d\n" % f)
    print(f"{len(vertices)} vertices, {len(out)} faces")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: centroid_split.py IN.obj OUT.obj")
    main(sys.argv[1], sys.argv[2])
