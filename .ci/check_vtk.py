#!/usr/bin/env python3
"""Independent check of a demae run's ParaView files (`--vtk`), with the PyPI `meshio` reader
(not our code, not vtkio) and the standard library's XML and CSV readers.

    check_vtk.py RUN_DIR
    check_vtk.py --partial RUN_DIR

RUN_DIR is one test's folder (summary.json, cracks.csv, vtk/). With --partial (a killed run's
folder: no summary.json), only that the collections name whole frames: every file they name
opens, every frame has each kind, the same sphere count in every frame. Otherwise it checks:

* vtk/run.pvd and the per-kind particles.pvd, cracks.pvd, membrane.pvd parse; every file they
  name opens with meshio; they name exactly the .vtu files in the folder, three (two without a
  membrane) per timestep, timesteps increasing, as many frames as summary.json's vtk.frames;
* particles: one vertex cell per point, as many points as summary.json's pack.particles, the
  arrays id, radius, displacement (3), velocity (3), bonded_fraction in [0, 1]; the radii the same
  in every frame and their range the scene's [R_min, R_max] (up to the one factor that the mould
  genesis grows every radius by to reach its packing stress: their ratio within 3 % of the
  scene's, R_min within 15 %); every centre in the specimen frame (metres, origin at the centre of
  the bottom face, z up);
* cracks: the arrays id, type (0/1), time, axial_strain, event_id, bond_radius, normal (unit);
  each frame's cracks the first ones of the next; the last frame's cracks those of cracks.csv
  (count, position, type, time, AE event id);
* membrane: triangles only, on its nodes, the same mesh in every frame, about the specimen's radius.

Exits 0 if everything passes; otherwise prints each failure and exits 1. Needs: pip install meshio
"""

import csv
import json
import math
import os
import sys
import xml.etree.ElementTree as ET

try:
    import meshio
    import numpy as np
except ImportError as e:  # pragma: no cover
    sys.exit(f"check_vtk: missing Python package ({e}); pip install meshio")

PARTS = ["particles", "cracks", "membrane"]
ARRAYS = {
    "particles": {"id": 1, "radius": 1, "displacement": 3, "velocity": 3, "bonded_fraction": 1},
    "cracks": {
        "id": 1,
        "type": 1,
        "time": 1,
        "axial_strain": 1,
        "event_id": 1,
        "bond_radius": 1,
        "normal": 3,
    },
    "membrane": {},
}

failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
    return ok


def collection(path):
    """The (timestep, part, file) entries of a .pvd file."""
    root = ET.parse(path).getroot()
    check(root.get("type") == "Collection", f"{path}: not a VTK collection")
    return [
        (float(d.get("timestep")), int(d.get("part")), d.get("file"))
        for d in root.iter("DataSet")
    ]


def arrays_ok(name, mesh, part):
    n = len(mesh.points)
    for key, comp in ARRAYS[part].items():
        a = mesh.point_data.get(key)
        if not check(a is not None, f"{name}: no point array {key}"):
            continue
        shape = (n,) if comp == 1 else (n, comp)
        check(a.shape == shape, f"{name}: {key} has shape {a.shape}, expected {shape}")


def partial(run):
    vtk = os.path.join(run, "vtk")
    entries = collection(os.path.join(vtk, "run.pvd"))
    per_part = {}
    for _, p, f in entries:
        per_part.setdefault(p, []).append(f)
    counts = {len(v) for v in per_part.values()}
    check(len(counts) == 1 and len(per_part) >= 2, f"run.pvd: files per part {[(PARTS[p], len(v)) for p, v in per_part.items()]}")
    n = set()
    for _, p, f in entries:
        try:
            m = meshio.read(os.path.join(vtk, f))
        except Exception as e:  # noqa: BLE001 (any reader failure is a failure)
            check(False, f"{f}: meshio cannot read it: {e}")
            continue
        if PARTS[p] == "particles":
            n.add(len(m.points))
    check(len(n) == 1, f"sphere counts {sorted(n)} across the frames")
    if not failures:
        print(f"check_vtk: {len(entries)} files named in run.pvd, all whole ({counts.pop()} frames of {len(n) and n.pop()} spheres)")


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--partial":
        return partial(sys.argv[2])
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    run = sys.argv[1]
    vtk = os.path.join(run, "vtk")
    summary = json.load(open(os.path.join(run, "summary.json")))
    scene = summary["scene"]
    n_particles = summary["pack"]["particles"]
    r_min, ratio = scene["rmin"], scene["ratio"]
    radius, height = scene["radius"], scene["height"]

    entries = collection(os.path.join(vtk, "run.pvd"))
    parts = sorted({p for _, p, _ in entries})
    kinds = [PARTS[p] for p in parts]
    check(kinds in (PARTS, PARTS[:2]), f"run.pvd: parts {kinds}")
    frames = {}
    for t, p, f in entries:
        frames.setdefault(PARTS[p], []).append((t, f))
    n_frames = len(frames["particles"])
    check(n_frames == summary["vtk"]["frames"], f"run.pvd: {n_frames} frames, summary.json says {summary['vtk']['frames']}")
    for k in kinds:
        check(len(frames[k]) == n_frames, f"run.pvd: {len(frames[k])} {k} files for {n_frames} frames")
        times = [t for t, _ in frames[k]]
        check(all(a < b for a, b in zip(times, times[1:])), f"run.pvd: {k} timesteps not increasing")
        own = [(t, f) for t, _, f in collection(os.path.join(vtk, f"{k}.pvd"))]
        check(own == frames[k], f"{k}.pvd names other files than run.pvd's {k} part")
    named = {f for _, _, f in entries}
    there = {f for f in os.listdir(vtk) if f.endswith(".vtu")}
    check(named == there, f"the .pvd names {len(named)} files, the folder holds {len(there)} .vtu files: {sorted(named ^ there)[:5]}")

    meshes = {k: [] for k in kinds}
    for k in kinds:
        for _, f in frames[k]:
            try:
                meshes[k].append((f, meshio.read(os.path.join(vtk, f))))
            except Exception as e:  # noqa: BLE001 (any reader failure is a failure)
                check(False, f"{f}: meshio cannot read it: {e}")
    if failures:
        return
    check_particles(meshes["particles"], n_particles, r_min, ratio, radius, height)
    check_cracks(meshes["cracks"], os.path.join(run, "cracks.csv"))
    if "membrane" in meshes:
        check_membrane(meshes["membrane"], radius, height)
    last = meshes["particles"][-1][1]
    print(
        f"check_vtk: {n_frames} frames of {', '.join(kinds)}; {len(last.points)} spheres, "
        f"radius {last.point_data['radius'].min() * 1e3:.4f}–{last.point_data['radius'].max() * 1e3:.4f} mm "
        f"(scene {r_min * 1e3:.4f}–{r_min * ratio * 1e3:.4f} mm); "
        f"{len(meshes['cracks'][-1][1].points)} cracks in the last frame"
    )


def check_particles(meshes, n, r_min, ratio, radius, height):
    r0 = None
    for f, m in meshes:
        check(len(m.points) == n, f"{f}: {len(m.points)} points, the pack has {n}")
        cells = [(c.type, len(c.data)) for c in m.cells]
        check(cells == [("vertex", n)], f"{f}: cells {cells}, expected {n} vertices")
        arrays_ok(f, m, "particles")
        if failures:
            return
        check(np.array_equal(m.point_data["id"], np.arange(n)), f"{f}: ids not 0..{n - 1}")
        b = m.point_data["bonded_fraction"]
        check(b.min() >= 0.0 and b.max() <= 1.0, f"{f}: bonded_fraction outside [0, 1]")
        r = m.point_data["radius"]
        if r0 is None:
            r0 = r
        check(np.array_equal(r, r0), f"{f}: radii differ from the first frame's")
        rho = np.hypot(m.points[:, 0], m.points[:, 1])
        z = m.points[:, 2]
        check(rho.max() < 1.3 * radius and z.min() > -0.1 * height and z.max() < 1.1 * height,
              f"{f}: centres outside the specimen frame (r ≤ {rho.max():.4g} m, z {z.min():.4g}–{z.max():.4g} m)")
    lo, hi = float(r0.min()), float(r0.max())
    check(abs(hi / lo / ratio - 1.0) < 0.03, f"radius range {lo:.6g}–{hi:.6g} m: ratio {hi / lo:.4f}, the scene's {ratio}")
    check(abs(lo / r_min - 1.0) < 0.15, f"smallest radius {lo:.6g} m, the scene's R_min {r_min:.6g} m")


def check_cracks(meshes, cracks_csv):
    previous = None
    for f, m in meshes:
        arrays_ok(f, m, "cracks")
        if failures:
            return
        n = len(m.points)
        if n:
            check([(c.type, len(c.data)) for c in m.cells] == [("vertex", n)], f"{f}: not one vertex per crack")
            check(np.array_equal(m.point_data["id"], np.arange(n)), f"{f}: ids not 0..{n - 1}")
            check(set(np.unique(m.point_data["type"])) <= {0, 1}, f"{f}: type not 0/1")
            norm = np.linalg.norm(m.point_data["normal"], axis=1)
            check(np.allclose(norm, 1.0, atol=1e-5), f"{f}: normals not unit")
        if previous is not None:
            k = len(previous.points)
            check(n >= k and np.array_equal(m.points[:k], previous.points), f"{f}: the earlier frame's cracks are not its first ones")
        previous = m
    rows = list(csv.DictReader(open(cracks_csv)))
    f, m = meshes[-1]
    if not check(len(m.points) == len(rows), f"{f}: {len(m.points)} cracks, cracks.csv has {len(rows)}"):
        return
    xyz = np.array([[float(r["x_mm"]), float(r["y_mm"]), float(r["z_mm"])] for r in rows]) * 1e-3
    check(np.abs(m.points - xyz).max() < 1e-7, f"{f}: positions differ from cracks.csv's")
    kind = np.array([0 if r["kind"] == "tensile" else 1 for r in rows])
    check(np.array_equal(m.point_data["type"], kind), f"{f}: types differ from cracks.csv's")
    event = np.array([int(r["event_id"]) if r["event_id"] else -1 for r in rows])
    check(np.array_equal(m.point_data["event_id"], event), f"{f}: event ids differ from cracks.csv's")
    time = np.array([float(r["time_s"]) for r in rows])
    check(np.allclose(m.point_data["time"], time, rtol=1e-8, atol=0), f"{f}: times differ from cracks.csv's")


def check_membrane(meshes, radius, height):
    first = None
    for f, m in meshes:
        tri = [c for c in m.cells if c.type == "triangle"]
        check(len(tri) == len(m.cells) == 1 and len(tri[0].data) > 0, f"{f}: cells {[c.type for c in m.cells]}, expected triangles only")
        if failures:
            return
        t = tri[0].data
        check(t.min() >= 0 and t.max() < len(m.points), f"{f}: triangle node out of range")
        if first is None:
            first = t
        check(np.array_equal(t, first), f"{f}: another mesh than the first frame's")
        rho = np.hypot(m.points[:, 0], m.points[:, 1]).mean()
        check(abs(rho / radius - 1.0) < 0.2, f"{f}: mean node radius {rho:.4g} m, the specimen's {radius:.4g} m")


if __name__ == "__main__":
    main()
    for f in failures[:20]:
        print(f"check_vtk: FAIL {f}")
    if failures:
        print(f"check_vtk: {len(failures)} failures")
        sys.exit(1)
    print("check_vtk: passed")
