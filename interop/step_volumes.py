"""Imports a STEP file with gmsh's OpenCASCADE kernel and reports the volumes it finds.

Usage: python step_volumes.py FILE.step   (or FILE.geo: the script's geometry is built, not
meshed, and volumes are named by their physical group)
Prints one JSON object:
  {"gmsh": version, "volumes": [{"tag", "name", "faces", "volume", "volume_spread",
   "occ_mass"}], "log_warnings": [...], "log_errors": [...]}

`volume` is the divergence theorem V = ∮ z n_z dA over the imported faces, integrated on each
face's parameter rectangle (as reported by gmsh) with composite Gauss-Legendre quadrature
(24 u panels x 256-8192 v panels, doubled until converged, of 4 x 4 points) from the derivatives gmsh evaluates on the OpenCASCADE
surfaces; each face's normal σ_u × σ_v is oriented out of the volume by probing
gmsh.model.isInside on both sides of a point of the face. `volume_spread` is the largest relative difference between the x, y and z forms of
the same theorem (a consistency check: near 0 when the face domains are what the quadrature
assumes). `occ_mass` is gmsh.model.occ.getMass, OpenCASCADE's non-adaptive Gauss integration
(BRepGProp::VolumeProperties), which is known to be inaccurate on long multi-span B-spline
surfaces; it is reported, not used for checks.
"""
import json
import sys

import gmsh
import numpy as np


def gauss(a, b, panels, order=4):
    x, w = np.polynomial.legendre.leggauss(order)
    edges = np.linspace(a, b, panels + 1)
    h = 0.5 * (edges[1:] - edges[:-1])
    c = 0.5 * (edges[1:] + edges[:-1])
    pts = (c[:, None] + h[:, None] * x[None, :]).ravel()
    wts = (h[:, None] * w[None, :]).ravel()
    return pts, wts


def face_flux(tag):
    """(∫ x n_x, ∫ y n_y, ∫ z n_z) over the face with the surface's own normal σ_u × σ_v, and a
    point of the face with that normal there. The v panels are doubled (from 256, up to 8192)
    until the flux changes by less than 1e-7 of its size: profile splines may have knot
    spans far shorter than a panel."""
    (u0, v0), (u1, v1) = gmsh.model.getParametrizationBounds(2, tag)
    us, wu = gauss(u0, u1, 24)
    prev = None
    panels = 256
    while True:
        vs, wv = gauss(v0, v1, panels)
        uu, vv = np.meshgrid(us, vs, indexing="ij")
        ww = np.outer(wu, wv).ravel()
        par = np.c_[uu.ravel(), vv.ravel()].ravel()
        xyz = np.array(gmsh.model.getValue(2, tag, par)).reshape(-1, 3)
        der = np.array(gmsh.model.getDerivative(2, tag, par)).reshape(-1, 6)
        n = np.cross(der[:, :3], der[:, 3:])
        flux = np.array([np.sum(xyz[:, k] * n[:, k] * ww) for k in range(3)])
        if prev is not None and np.abs(flux - prev).max() <= 1e-7 * max(np.abs(flux).max(), 1e-300):
            break
        if panels >= 8192:
            break
        prev = flux
        panels *= 2
    # A probe inside the face (nearest the middle of its parameter rectangle) where the
    # normal is well defined.
    nn = np.einsum("ij,ij->i", n, n)
    mid = (uu.ravel() - 0.5 * (u0 + u1)) ** 2 / (u1 - u0) ** 2 + (vv.ravel() - 0.5 * (v0 + v1)) ** 2 / (v1 - v0) ** 2
    mid[nn < 0.01 * nn.max()] = np.inf
    i = int(np.argmin(mid))
    return flux, xyz[i], n[i] / np.linalg.norm(n[i])


def outward_sign(vol, point, normal):
    """+1 when `normal` at `point` (on the boundary of volume `vol`) points out of it."""
    bb = gmsh.model.getBoundingBox(3, vol)
    eps = 1e-6 * max(bb[3] - bb[0], bb[4] - bb[1], bb[5] - bb[2])
    out = gmsh.model.isInside(3, vol, list(point + eps * normal))
    inn = gmsh.model.isInside(3, vol, list(point - eps * normal))
    if out == inn:
        return 0.0
    return 1.0 if inn else -1.0


def entity_name(dim, tag):
    name = gmsh.model.getEntityName(dim, tag)
    if not name:
        groups = gmsh.model.getPhysicalGroupsForEntity(dim, tag)
        if len(groups):
            name = gmsh.model.getPhysicalName(dim, int(groups[0]))
    return name


def main(path):
    gmsh.initialize(["-noenv"], readConfigFiles=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.logger.start()
    try:
        if path.endswith(".geo"):
            gmsh.open(path)
        else:
            gmsh.model.occ.importShapes(path)
            gmsh.model.occ.synchronize()
        vols = []
        for dim, tag in gmsh.model.getEntities(3):
            faces = gmsh.model.getBoundary([(dim, tag)], oriented=False)
            flux = np.zeros(3)
            unsure = 0
            for _, f in faces:
                fl, p, n = face_flux(abs(f))
                sign = outward_sign(tag, p, n)
                unsure += sign == 0.0
                flux += sign * fl
            v = float(flux[2])
            vols.append({
                "tag": tag,
                "name": entity_name(dim, tag),
                "faces": len(faces),
                "volume": v,
                "volume_spread": float((flux.max() - flux.min()) / abs(v)) if v else None,
                "occ_mass": gmsh.model.occ.getMass(dim, tag),
                "faces_without_orientation": int(unsure),
            })
        log = gmsh.logger.get()
        out = {
            "gmsh": gmsh.__version__,
            "volumes": vols,
            "log_warnings": [l for l in log if l.startswith("Warning")],
            "log_errors": [l for l in log if l.startswith("Error")],
        }
    finally:
        gmsh.logger.stop()
        gmsh.finalize()
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
