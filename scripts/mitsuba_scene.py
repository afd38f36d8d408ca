"""The one reader of OBJ + MTL scenes for the Mitsuba scripts (mitsuba_reference.py,
mitsuba_textured.py, mitsuba_rays.py, mitsuba_peer.py), and the camera and integrator they share.

Mitsuba's OBJ loader ignores MTL files, so a scene is split here into one OBJ per material
(`split_obj`, read back by Mitsuba's own loader) and its MTL read into a dict per material
(`parse_mtl`); each script picks the BSDFs of its shapes (`add_shapes`), and the two reference
renders share their command line and render (`reference_args`, `render_reference`). Pure
Python: imports Mitsuba only inside `scene_dict` and `render_reference`, so a script may set its
variant (and time its import) first.
"""
import argparse
import os
import tempfile
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
# The bundled scenes, each with its clustray sidecar (camera, size) as SCENE[:-4] + ".toml".
CORNELL_BOX = os.path.join(HERE, "..", "scenes", "cornell-box.obj")
CORNELL_TEXTURED = os.path.join(HERE, "..", "scenes", "cornell-textured.obj")
CORNELL_METAL = os.path.join(HERE, "..", "scenes", "cornell-metal.obj")


def sidecar(obj_path):
    """The clustray sidecar SCENE.toml beside the OBJ SCENE.obj (camera, size, environment)."""
    with open(obj_path[:-4] + ".toml", "rb") as f:
        return tomllib.load(f)


def parse_mtl(path):
    """{name: material} of the MTL file `path`. Each material has `Kd` (default 0.5 grey) and
    `Ke` (default black) as three floats, and where the MTL gives them `map_Kd` (diffuse
    texture) and `map_d` (alpha cut-out mask) as paths: the MTL's directory joined with the
    statement's last word (options before the file name are skipped), and `Pr`, `Pm` (PBR
    roughness and metalness) as floats. Nothing else is read: the scripts convert Lambertian
    reflectance, emission, cut-outs and metals only."""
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
        elif p[0] in ("Pr", "Pm") and cur:
            mats[cur][p[0]] = float(p[1])
    return mats


def obj_index(token, count, what, path):
    """The 0-based index of the OBJ index `token` (1-based, or negative: relative to the
    `count` elements read so far)."""
    i = int(token)
    if i > 0:
        return i - 1
    if i < 0 and count + i >= 0:
        return count + i
    raise ValueError(f"{path}: {what} index {i} out of range ({count} read so far)")


def read_obj(path):
    """(vertices, texture coordinates, {material: [triangle]}, mtllib) of the OBJ `path`. A
    triangle is three corners (vertex index, texture coordinate index or None), 0-based;
    polygons are fanned (the faces are convex), negative (relative) indices resolved."""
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
                vi = obj_index(s[0], len(verts), "vertex", path)
                ti = obj_index(s[1], len(uvs), "texture", path) if len(s) > 1 and s[1] else None
                corners.append((vi, ti))
            for k in range(1, len(corners) - 1):
                faces.setdefault(cur, []).append((corners[0], corners[k], corners[k + 1]))
    return verts, uvs, faces, mtllib


def split_obj(path, out_dir, texcoords=False):
    """Writes one OBJ per material of the OBJ `path` into `out_dir` (`MATERIAL.obj`, unshared
    vertices, in the scene's face order) and returns ({material: file}, the MTL's path).

    With `texcoords`, a material's file keeps the texture coordinates when all its corners have
    them (without them, the files have positions only: Mitsuba then derives its shading frame's
    tangent from the normal alone, as the untextured references always did)."""
    verts, uvs, faces, mtllib = read_obj(path)
    if mtllib is None:
        raise ValueError(f"{path}: no mtllib")
    files = {}
    for mat, tris in faces.items():
        f = os.path.join(out_dir, f"{mat}.obj")
        textured = texcoords and all(c[1] is not None for t in tris for c in t)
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


def scene_dict(cam, width, height, spp, max_depth, rr_depth=None):
    """A Mitsuba scene dict (no shapes yet) with clustray's conventions: `path` integrator with
    `max_depth` = clustray's `--max-depth` + 1 (Mitsuba counts the camera segment; `rr_depth`
    passed on when given), pinhole camera from the sidecar's `[camera]` `cam` with a vertical
    fov, box pixel filter, RGB film, independent sampler. Call after `mi.set_variant`."""
    import mitsuba as mi

    integrator = {"type": "path", "max_depth": max_depth + 1}
    if rr_depth is not None:
        integrator["rr_depth"] = rr_depth
    return {
        "type": "scene",
        "integrator": integrator,
        "sensor": {
            "type": "perspective",
            "fov": cam["fov"],
            "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=cam["position"], target=cam["target"], up=cam["up"]
            ),
            "film": {
                "type": "hdrfilm",
                "width": width,
                "height": height,
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
            "sampler": {"type": "independent", "sample_count": spp},
        },
    }


def reference_args():
    """The command line the reference renders share: `OUT.exr`, `--spp` (4096), `--size` (64)
    and `--max-depth` (8, clustray's); a script adds its own options after these."""
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--spp", type=int, default=4096)
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--max-depth", type=int, default=8)
    return ap


def diffuse(rgb):
    """A Lambertian BSDF of constant reflectance `rgb`."""
    return {"type": "diffuse", "reflectance": {"type": "rgb", "value": rgb}}


def add_shapes(scene, files, mats, bsdf):
    """Adds to the scene dict `scene` one shape per material file of `split_obj` (`files`),
    named after its material in `mats` (`parse_mtl`): face normals, the BSDF `bsdf(material)`
    and, where `Ke` > 0, a one-sided area emitter of radiance `Ke` on the winding's front."""
    for name, f in files.items():
        m = mats[name]
        shape = {"type": "obj", "filename": f, "face_normals": True, "bsdf": bsdf(m)}
        if max(m["Ke"]) > 0:
            shape["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": m["Ke"]}}
        scene[name] = shape


def render_reference(obj_path, a, bsdf, texcoords=False):
    """Renders the scene `obj_path` with its sidecar's camera into `a.out` (square, `a.size`
    pixels, `a.spp` samples, clustray's `a.max_depth`), a shape per material with
    `bsdf(material)` (`add_shapes`; texture coordinates kept with `texcoords`), and says so.
    Call after `mi.set_variant`."""
    import mitsuba as mi

    cam = sidecar(obj_path)["camera"]
    with tempfile.TemporaryDirectory() as tmp:
        files, mtl = split_obj(obj_path, tmp, texcoords=texcoords)
        scene = scene_dict(cam, a.size, a.size, a.spp, a.max_depth)
        add_shapes(scene, files, parse_mtl(mtl), bsdf)
        img = mi.render(mi.load_dict(scene))
        mi.util.write_bitmap(a.out, img)
    print("wrote", a.out)
