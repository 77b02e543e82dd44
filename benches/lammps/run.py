#!/usr/bin/env python3
"""Time LAMMPS's bonded-particle model (BPM) on demae's specimen: benches/lammps/in.bpm through the
LAMMPS Python wheel (`pip install lammps==2024.8.29`), serial or with OpenMP threads, or (with
`--mpi N`) the wheel's `lmp` executable under `mpiexec -n N`.

    python benches/lammps/run.py --prefix /tmp/lmpbench/specimen [--pair granular|hooke]
        [--overlay yes|no] [--threads N] [--mpi N] [--warmup 500] [--steps 2000] [--json]

The prefix is that of the files `cargo run --release --example export_lammps -- SCENE OUT.data`
wrote (OUT.data, OUT.bond_coeffs.lmp, OUT.pair_granular.lmp, OUT.params.lmp). The timed figure
is LAMMPS's own "Loop time" of the second `run` (the timed steps; the run's setup, with its
neighbour build, is outside it), cross-checked by the Python wall time of that run (in-process
mode). Prints particles, bonds (read, intact after the warm-up and after the timed steps,
broken), steps, wall time, particle-steps/s, neighbour-list builds and LAMMPS's time breakdown.
"""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
NUM = r"([0-9.eE+-]+)"


def parse_log(text):
    """The summaries of each `run` in a LAMMPS log: loop time, steps, atoms, breakdown, builds."""
    runs = []
    loop = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
    for m in loop.finditer(text):
        start = m.end()
        nxt = loop.search(text, start)
        chunk = text[start : nxt.start() if nxt else len(text)]
        r = {
            "loop_time_s": float(m.group(1)),
            "procs": int(m.group(2)),
            "steps": int(m.group(3)),
            "atoms": int(m.group(4)),
        }
        th = re.search(r"(\d+\.\d+)% CPU use with (\d+) MPI tasks x (\d+) OpenMP threads", chunk)
        if th:
            r["cpu_use_pct"] = float(th.group(1))
            r["mpi_tasks"] = int(th.group(2))
            r["omp_threads"] = int(th.group(3))
        sections = {}
        for line in chunk.splitlines():
            mm = re.match(r"^(Pair|Bond|Neigh|Comm|Output|Modify|Other)\s*\|", line)
            if mm:
                # columns: section | min | avg | max | %varavg | %total (Other: avg only)
                cols = [c.strip() for c in line.split("|")]
                try:
                    sections[mm.group(1)] = float(cols[2])
                except (IndexError, ValueError):
                    pass
        r["sections_s"] = sections
        nb = re.search(r"Neighbor list builds = (\d+)", chunk)
        db = re.search(r"Dangerous builds = (\d+)", chunk)
        r["neighbor_builds"] = int(nb.group(1)) if nb else None
        r["dangerous_builds"] = int(db.group(1)) if db else None
        tn = re.search(r"Total # of neighbors = (\d+)", chunk)
        r["neighbors"] = int(tn.group(1)) if tn else None
        runs.append(r)
    return runs


def lammps_vars(a):
    out = []
    for k, v in [("prefix", a.prefix), ("pair", a.pair), ("overlay", a.overlay),
                 ("nwarm", a.warmup), ("nsteps", a.steps)]:
        out += ["-var", k, str(v)]
    return out


def run_in_process(a, log):
    """The wheel's library in this process; returns the Python wall times of the `run` commands."""
    from lammps import lammps

    args = ["-log", log, "-screen", "none", "-nocite"]
    if a.threads > 1:
        args += ["-sf", "omp", "-pk", "omp", str(a.threads)]
    lmp = lammps(cmdargs=args + lammps_vars(a))
    # the input up to its first `run` at once (it has & continuation lines), then each command
    # from there on its own, the runs timed
    lines = open(a.input).read().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.strip().startswith("run "))
    lmp.commands_string("\n".join(lines[:k]))
    wall = []
    for ln in lines[k:]:
        t0 = time.perf_counter()
        lmp.command(ln)
        if ln.strip().startswith("run "):
            wall.append(time.perf_counter() - t0)
    version = lmp.version()
    lmp.close()
    return wall, version


def run_mpi(a, log):
    """`mpiexec -n N lmp -in in.bpm` (the wheel's executable, its bundled MPICH)."""
    mpiexec = shutil.which(a.mpiexec) or a.mpiexec
    lmp = shutil.which("lmp", path=os.path.dirname(sys.executable)) or shutil.which("lmp")
    if not lmp:
        sys.exit("the wheel's lmp executable was not found next to this Python")
    cmd = [mpiexec, "-n", str(a.mpi), lmp, "-in", a.input, "-log", log, "-screen", "none", "-nocite"]
    if a.threads > 1:
        cmd += ["-sf", "omp", "-pk", "omp", str(a.threads)]
    cmd += lammps_vars(a)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=dict(os.environ, OMP_NUM_THREADS=str(a.threads)))
    return [time.perf_counter() - t0], None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--prefix", required=True, help="exported files without extension")
    ap.add_argument("--pair", choices=["granular", "hooke"], default="granular")
    ap.add_argument("--overlay", choices=["yes", "no"], default="yes")
    ap.add_argument("--threads", type=int, default=1, help="OpenMP threads (>1: -sf omp -pk omp N)")
    ap.add_argument("--mpi", type=int, default=0, help="MPI ranks: run the lmp executable under mpiexec")
    ap.add_argument("--mpiexec", default="mpiexec")
    ap.add_argument("--warmup", type=int, default=500)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--input", default=os.path.join(HERE, "in.bpm"))
    ap.add_argument("--log", default=None, help="LAMMPS log file (default: a temporary file)")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of text")
    a = ap.parse_args()

    log = a.log or tempfile.NamedTemporaryFile(prefix="lmp-bpm-", suffix=".log", delete=False).name
    if a.mpi > 0:
        wall, version = run_mpi(a, log)
    else:
        wall, version = run_in_process(a, log)

    text = open(log).read()
    if version is None:
        mv = re.search(r"LAMMPS \(([^)]+)\)", text)
        version = mv.group(1) if mv else "?"
    runs = parse_log(text)
    if len(runs) < 2:
        sys.exit(f"expected two runs in {log}, found {len(runs)}")
    warm, timed = runs[-2], runs[-1]
    m0 = re.search(r"\n\s*(\d+)\s+bonds\n", text)
    bonds_read = int(m0.group(1)) if m0 else None
    mw = re.search(r"\nBENCH warmup_done bonds_intact " + NUM, text)
    bonds_warm = int(round(float(mw.group(1)))) if mw else None
    mt = re.search(r"\nBENCH timed_done bonds_intact " + NUM + r" atoms (\d+) xlo " + NUM + " xhi " + NUM
                   + " zlo " + NUM + " zhi " + NUM + " zcm " + NUM, text)
    if not mt:
        sys.exit(f"no BENCH timed_done line in {log}")
    bonds_after = int(round(float(mt.group(1))))
    natoms = int(mt.group(2))
    xlo, xhi, zlo, zhi, zcm = (float(mt.group(i)) for i in range(3, 8))
    dt = float(re.search(r"variable dt equal " + NUM, text).group(1))
    vp = float(re.search(r"variable vplaten equal " + NUM, text).group(1))
    height = float(re.search(r"variable height equal " + NUM, text).group(1))
    pbot = vp * dt * (warm["steps"] + timed["steps"])

    par = f"{a.mpi} MPI ranks x {a.threads} OpenMP threads" if a.mpi else f"{a.threads} OpenMP thread(s), 1 process"
    res = {
        "code": f"LAMMPS {version} (Python wheel), bond_style bpm/rotational, pair {a.pair}, overlay/pair {a.overlay}",
        "parallel": par,
        "threads": a.threads,
        "mpi_ranks": a.mpi or 1,
        "particles": natoms,
        "bonds_read": bonds_read,
        "bonds_intact_after_warmup": bonds_warm,
        "bonds_intact_after_timed": bonds_after,
        "bonds_broken_warmup": (bonds_read - bonds_warm) if None not in (bonds_read, bonds_warm) else None,
        "bonds_broken_timed": (bonds_warm - bonds_after) if bonds_warm is not None else None,
        "steps": timed["steps"],
        "wall_time_s": timed["loop_time_s"],
        "python_wall_time_s": wall[-1] if (wall and not a.mpi) else None,
        "particle_steps_per_s": natoms * timed["steps"] / timed["loop_time_s"],
        "ms_per_step": timed["loop_time_s"] / timed["steps"] * 1e3,
        "neighbor_builds_timed": timed["neighbor_builds"],
        "dangerous_builds_timed": timed["dangerous_builds"],
        "neighbor_pairs": timed["neighbors"],
        "neighbor_builds_warmup": warm["neighbor_builds"],
        "sections_s": timed["sections_s"],
        "cpu_use_pct": timed.get("cpu_use_pct"),
        "mpi_tasks": timed.get("mpi_tasks"),
        "omp_threads": timed.get("omp_threads"),
        "extent_after": {"xlo": xlo, "xhi": xhi, "zlo": zlo, "zhi": zhi, "zcm": zcm,
                         "platen_bottom": pbot, "platen_top": height - pbot},
        "log": log,
    }
    if a.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"{k:>28}: {v}")


if __name__ == "__main__":
    main()
