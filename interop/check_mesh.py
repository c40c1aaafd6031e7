"""Reads eyeforge mesh exports with meshio and gmsh's Python API and prints one JSON object.

Usage: check_mesh.py DIR
DIR holds mesh.msh / mesh.vtu / mesh.inp / mesh.feb (whichever exist) and quality.json.
For each file: node and element counts as the reader sees them, per-tissue element counts and
(3D) volumes computed by the reader, and for the .msh gmsh's own Jacobian determinants
(minimum over all elements, in gmsh's convention).
"""
import json
import os
import sys

import numpy as np

out = {}
d = sys.argv[1]
q = json.load(open(os.path.join(d, "quality.json")))
dim = q["report"]["dim"]
tissues = [t["name"] for t in q["report"]["tissues"]]


def tet_volumes(p, c):
    a, b, cc, dd = p[c[:, 0]], p[c[:, 1]], p[c[:, 2]], p[c[:, 3]]
    return np.einsum("ij,ij->i", b - a, np.cross(cc - a, dd - a)) / 6.0


def wedge_volumes(p, c):
    # meshio's wedge order is Gmsh's ((0,1,2) normal toward (3,4,5)); its VTU reader converts
    # VTK wedges ((0,1,2) normal away from (3,4,5)) to it, so no permutation here.
    t = lambda i, j, k, l: tet_volumes(p, c[:, [i, j, k, l]])
    return t(0, 1, 2, 3) + t(1, 2, 3, 4) + t(2, 3, 4, 5)


def tri_area(p, c):
    a, b, cc = p[c[:, 0]], p[c[:, 1]], p[c[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (cc[:, 1] - a[:, 1]) - (cc[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))


def volumes(p, ctype, c, fmt):
    if ctype == "wedge15" and fmt == "vtu":
        # meshio reorders VTK's linear wedge to Gmsh's orientation but keeps VTK's quadratic
        # wedge as VTK defines it, (0,1,2) normal away from (3,4,5).
        c = c[:, [0, 2, 1, 3, 5, 4]]
    if ctype.startswith("tetra"):
        return tet_volumes(p, c)
    # Quadratic kinds: the volume of the corners' linear element.
    if ctype in ("wedge", "wedge15"):
        return wedge_volumes(p, c)
    if ctype in ("pyramid", "pyramid13"):
        return tet_volumes(p, c[:, [0, 1, 2, 4]]) + tet_volumes(p, c[:, [0, 2, 3, 4]])
    if ctype in ("hexahedron", "hexahedron20"):  # Abaqus collapsed C3D8/C3D20 pyramids
        return tet_volumes(p, c[:, [0, 1, 2, 4]]) + tet_volumes(p, c[:, [0, 2, 3, 4]])
    if ctype.startswith("triangle"):
        return tri_area(p, c)
    return None


import meshio
import meshio._mesh as _mesh
import meshio.abaqus._abaqus as _abq

# meshio 5.3 knows the 15-node wedge and 13-node pyramid in every reader but leaves them out of
# its table of cell dimensions, so that building their cell blocks fails with KeyError.
_mesh.topological_dimension.setdefault("wedge15", 3)
_mesh.topological_dimension.setdefault("pyramid13", 3)

# meshio 5.3 has no axisymmetric Abaqus elements; CAX3/CAX6 share the node order of its
# "triangle"/"triangle6" (corners counter-clockwise in (r, z), then mid-sides 12, 23, 31).
_abq.abaqus_to_meshio_type.setdefault("CAX3", "triangle")
_abq.abaqus_to_meshio_type.setdefault("CAX6", "triangle6")

cell_dim = {"triangle": 2, "triangle6": 2, "tetra": 3, "tetra10": 3, "wedge": 3, "pyramid": 3, "hexahedron": 3,
            "wedge15": 3, "pyramid13": 3, "hexahedron20": 3}
for fmt in ["msh", "vtu", "inp"]:
    path = os.path.join(d, "mesh." + fmt)
    if not os.path.exists(path):
        continue
    try:
        m = meshio.read(path)
    except Exception as e:  # report, do not crash: the Rust test asserts on it
        out["meshio_" + fmt] = {"error": str(e)}
        continue
    r = {"nodes": int(len(m.points)), "elements": 0, "min_measure": None, "tissue_elements": {}, "tissue_measure": {}}
    p = np.asarray(m.points, dtype=float)
    tissue_of = None
    if fmt == "msh":
        tissue_of = m.cell_data.get("gmsh:physical")
    elif fmt == "vtu":
        tissue_of = m.cell_data.get("tissue")
    for bi, blk in enumerate(m.cells):
        if cell_dim.get(blk.type) != dim:
            continue
        n = len(blk.data)
        r["elements"] += n
        v = volumes(p, blk.type, np.asarray(blk.data), fmt)
        if v is not None:
            mn = float(v.min())
            r["min_measure"] = mn if r["min_measure"] is None else min(mn, r["min_measure"])
        if tissue_of is not None:
            tags = np.asarray(tissue_of[bi]).astype(int)
            for k in np.unique(tags):
                name = tissues[k - 1] if fmt == "msh" else tissues[k]
                sel = tags == k
                r["tissue_elements"][name] = r["tissue_elements"].get(name, 0) + int(sel.sum())
                if v is not None:
                    r["tissue_measure"][name] = r["tissue_measure"].get(name, 0.0) + float(v[sel].sum())
    if fmt == "inp":
        # Element sets per tissue (meshio keeps ELSETs in cell_sets).
        for name in tissues:
            if name in m.cell_sets:
                r["tissue_elements"][name] = int(sum(len(x) for x in m.cell_sets[name] if x is not None))
        r["point_sets"] = sorted(m.point_sets.keys())
    out["meshio_" + fmt] = r

# gmsh's own reader and Jacobians.
import gmsh

path = os.path.join(d, "mesh.msh")
if os.path.exists(path):
    gmsh.initialize(["-noenv"])
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        gmsh.open(path)
        tags, _, _ = gmsh.model.mesh.getNodes()
        r = {"nodes": int(len(tags)), "elements": 0, "min_det_jacobian": None, "physical": {}}
        for (pd, pt) in gmsh.model.getPhysicalGroups():
            name = gmsh.model.getPhysicalName(pd, pt)
            n = 0
            for ent in gmsh.model.getEntitiesForPhysicalGroup(pd, pt):
                types, etags, _ = gmsh.model.mesh.getElements(pd, ent)
                n += sum(len(t) for t in etags)
            r["physical"][name] = {"dim": pd, "elements": n}
        types, etags, _ = gmsh.model.mesh.getElements(dim)
        for ty, et in zip(types, etags):
            r["elements"] += len(et)
            # Jacobians at the corners and the barycentre of each element.
            name, edim, order, nn, lc, nprim = gmsh.model.mesh.getElementProperties(ty)
            corners = np.asarray(lc).reshape(-1, edim)[:nprim]
            pts = np.vstack([corners, corners.mean(axis=0)])
            if edim < 3:
                pts = np.hstack([pts, np.zeros((len(pts), 3 - edim))])
            _, dets, _ = gmsh.model.mesh.getJacobians(ty, pts.flatten().tolist())
            mn = float(np.min(dets))
            r["min_det_jacobian"] = mn if r["min_det_jacobian"] is None else min(mn, r["min_det_jacobian"])
        out["gmsh_msh"] = r
    except Exception as e:
        out["gmsh_msh"] = {"error": str(e)}
    gmsh.finalize()

# FEBio: no reader in the venv; parse the XML with the standard library for counts.
path = os.path.join(d, "mesh.feb")
if os.path.exists(path):
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(path).getroot()
        mesh = root.find("Mesh")
        nodes = sum(len(n.findall("node")) for n in mesh.findall("Nodes"))
        els = {}
        for e in mesh.findall("Elements"):
            els[e.get("name")] = len(e.findall("elem"))
        doms = [s.get("name") for s in root.find("MeshDomains").findall("SolidDomain")]
        surfaces = {s.get("name"): len(list(s)) for s in mesh.findall("Surface")}
        nodesets = {s.get("name"): len([x for x in s.text.replace("\n", "").split(",") if x.strip()])
                    for s in mesh.findall("NodeSet")}
        out["feb_xml"] = {"version": root.get("version"), "nodes": nodes, "elements": sum(els.values()),
                          "element_sets": els, "domains": doms, "surfaces": surfaces,
                          "nodesets": nodesets}
    except Exception as e:
        out["feb_xml"] = {"error": str(e)}

print(json.dumps(out))
