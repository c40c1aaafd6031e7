"""How well can any estimator measure the model's radii on the phantoms of `eyeforge bench model`?

The corneal and lens radii of model.json are spheres fitted over a central zone (`radius_zone`
in crates/core/src/fit.rs: the central 3 mm; the anterior lens clear of the iris). On a noisy
photograph their precision has a floor that no segmentation can beat: the Cramér–Rao bound of
an unbiased estimate from the image pixels inside that zone.

For each phantom of `eyeforge bench model` (same seeds, styles, damage and JPEG), this script
renders the same phantom without sensor noise (`--noise 0`) and takes the phantom's noise
model (per-pixel Gaussian, covariance σ²(0.64 I + 0.36 11ᵀ) over R, G, B: the 0.8 per-channel
and 0.6 shared terms of crates/phantom/src/render.rs). For a surface whose edge moves along its
normal by δn(r) = nz (δz₀ + δc r²/2) (a sphere of apex z₀ and curvature c, to second order),
the Fisher information is

    F = Σ over both halves, ∫ ds  J(s) g gᵀ,   J(s) = ∫ dt (∂I/∂t)ᵀ Σ⁻¹ (∂I/∂t),

with ∂I/∂t the noise-free image's derivative across the edge (sampled along the true normal,
±4 px), ds the edge length in pixels and g = ppm·nz (1, r²/2). The bound on the relative
standard deviation of R = 1/c is sqrt((F⁻¹)_cc) / c. It leaves out what makes a real estimate
worse (JPEG, texture, the lens tilt and wall damage of some phantoms) and what could make it
better (using the surface outside the zone), so it is a floor for estimates from the zone.

It then runs `eyeforge bench model --json` on the same seeds and prints, per measurement and
style: the bound, the tolerance in units of the bound, how many phantoms an ideal unbiased
estimator at the bound would bring within tolerance (Σ 2Φ(tol/σ) − 1), and how many eyeforge
does.
"""

import argparse
import json
import math
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.ndimage import map_coordinates, spline_filter

NAMES = [
    "cornea_anterior_radius",
    "cornea_posterior_radius",
    "lens_anterior_radius",
    "lens_posterior_radius",
]


def bench_args(seed):
    """The phantom of `eyeforge bench model` row `seed` (crates/cli/src/cmd/bench.rs)."""
    style = "histology" if seed % 2 == 0 else "cryosection"
    damage = [
        d
        for d, on in [
            ("wall", seed % 3 == 0),
            ("tilt", seed % 3 == 1),
            ("cracks", seed % 5 == 2),
            ("fold", seed % 4 == 3),
        ]
        if on
    ]
    args = ["--seed", str(seed), "--style", style]
    if damage:
        args += ["--damage", ",".join(damage)]
    return style, args, ["--jpeg", "85"] if seed % 4 == 1 else []


def sag(r, R, Q):
    return r * r / (R * (1 + math.sqrt(1 - (1 + Q) * r * r / (R * R))))


def bound(clean_dir, noise):
    t = json.loads((clean_dir / "truth.json").read_text())
    a, ppm, m = t["anatomy"], t["px_per_mm"], t["measurements"]
    im = np.asarray(Image.open(clean_dir / "slice.png").convert("RGB")).astype(float)
    # Cubic B-spline coefficients once per channel (map_coordinates would redo it per call).
    coef = [spline_filter(im[:, :, c], order=3) for c in range(3)]
    d_ax = np.array(t["axis"]["direction"])
    apex = np.array(t["anterior_apex_px"])
    perp = np.array([-d_ax[1], d_ax[0]])
    cov = noise**2 * (0.64 * np.eye(3) + 0.36 * np.ones((3, 3)))
    icov = np.linalg.inv(cov)
    cct, acd, lt = (
        a["central_corneal_thickness"],
        a["anterior_chamber_depth"],
        a["lens_thickness"],
    )
    pupil_r = m["pupil_diameter"] / 2
    surfaces = {
        "cornea_anterior_radius": (0.0, "cornea_anterior", 1.5),
        "cornea_posterior_radius": (cct, "cornea_posterior", 1.5),
        "lens_anterior_radius": (cct + acd, "lens_anterior", min(1.5, max(0.5, pupil_r - 0.25))),
        "lens_posterior_radius": (cct + acd + lt, "lens_posterior", 1.5),
    }
    ts = np.arange(-4.0, 4.0001, 0.05)
    dr = 0.005
    out = {}
    for name, (z0, key, zone) in surfaces.items():
        R, Q = a[key + "_radius"], a[key + "_asphericity"] if key + "_asphericity" in a else 0.0
        fisher = np.zeros((2, 2))
        for side in (1, -1):
            for r in np.arange(dr / 2, zone, dr):
                z = z0 + sag(r, R, Q)
                slope = (sag(r + 1e-6, R, Q) - sag(r - 1e-6, R, Q)) / 2e-6
                nr, nz = -slope, 1.0
                norm = math.hypot(nr, nz)
                nr, nz = nr / norm, nz / norm
                p = apex + d_ax * z * ppm + perp * side * r * ppm
                nv = d_ax * nz + perp * side * nr
                xs, ys = p[0] + nv[0] * ts, p[1] + nv[1] * ts
                prof = np.stack(
                    [map_coordinates(k, [ys, xs], order=3, prefilter=False) for k in coef], axis=1
                )
                dI = np.gradient(prof, ts, axis=0)
                j = np.einsum("ti,ij,tj->t", dI, icov, dI).sum() * (ts[1] - ts[0])
                ds = dr * ppm / abs(nz)
                g = np.array([nz * ppm, nz * ppm * r * r / 2])
                fisher += j * ds * np.outer(g, g)
        c = 1.0 / m[name]
        out[name] = math.sqrt(np.linalg.inv(fisher)[1, 1]) / abs(c)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--eyeforge", required=True)
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()
    ef = args.eyeforge
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        rows = {}
        for seed in range(1, args.seeds + 1):
            style, base, jpeg = bench_args(seed)
            noisy, clean = tmp / f"n{seed}", tmp / f"c{seed}"
            subprocess.run([ef, "-q", "phantom", *base, *jpeg, "--out", str(noisy)], check=True)
            subprocess.run([ef, "-q", "phantom", *base, "--noise", "0", "--out", str(clean)], check=True)
            noise = json.loads((noisy / "truth.json").read_text())["params"]["noise"]
            rows[seed] = (style, bound(clean, noise))
        res = tmp / "bench.json"
        subprocess.run(
            [ef, "-q", "bench", "model", "--init", "oracle", "--seeds", str(args.seeds), "--json", str(res)],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        bench = {s["seed"]: s for s in json.loads(res.read_text())}
    phi = lambda x: 0.5 * (1 + math.erf(x / math.sqrt(2)))
    print(f"Cramér–Rao bound of the radius fits, {args.seeds} phantoms of `eyeforge bench model`")
    print()
    print(
        "| measurement | style | bound on σ(R)/R, min–max | tolerance / bound, median "
        "| expected within tolerance at the bound | eyeforge within tolerance |"
    )
    print("|---|---|---|---|---|---|")
    for name in NAMES:
        for style in ("cryosection", "histology"):
            sig, ratio, expect, got, count = [], [], 0.0, 0, 0
            for seed, (st, b) in rows.items():
                if st != style:
                    continue
                meas = next(
                    x for x in bench[seed]["model_accuracy"]["measurements"] if x["name"] == name
                )
                s = b[name] * abs(meas["truth"])
                q = meas["tolerance_mm"] / s
                sig.append(b[name])
                ratio.append(q)
                expect += 2 * phi(q) - 1
                got += bool(meas["within_tolerance"])
                count += 1
            if not count:
                continue
            ratio.sort()
            print(
                f"| {name} | {style} | {100 * min(sig):.2f}–{100 * max(sig):.2f} % "
                f"| {ratio[len(ratio) // 2]:.2f} | {expect:.1f} of {count} | {got} of {count} |"
            )


if __name__ == "__main__":
    main()
