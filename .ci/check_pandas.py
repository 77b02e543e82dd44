#!/usr/bin/env python3
"""Run the README's pandas one-liners against real output folders.

The lines are taken from the first ```python block under the README heading "Reading the
outputs in Python", so the README stays true: each line `name = <one expression>` is run as it
is written, with only the folder prefixes of its paths rewritten (`--map runs/triaxial=DIR`).
Each frame must have more than `min_rows` rows and the columns listed below for its name. A line
of the README without an expectation here, or an expectation without a line, fails the check; a
line whose file the CI does not make is skipped only when named with `--skip NAME` (listed at
the end).

    check_pandas.py README.md --map runs/triaxial=target/ci-run --map runs/four=... [--skip runs]
"""

import argparse
import json  # noqa: F401  (the README's lines use it)
import re
import sys

import pandas as pd  # noqa: F401  (the README's lines use it)

HEADING = "Reading the outputs in Python"

# name -> (columns that must be there, minimum number of rows)
EXPECT = {
    "ss": (["step", "time_s", "stage", "axial_strain", "deviatoric_stress_mpa",
            "volumetric_strain", "tensile_cracks", "shear_cracks", "platen_imbalance"], 1),
    "cracks": (["id", "time_s", "x_mm", "y_mm", "z_mm", "kind", "particle_a", "event_id"], 1),
    "events": (["id", "start_time_s", "x_mm", "n_cracks", "m0_nm", "mw", "iso_pct",
                "truncated", "mw_2d"], 1),
    "hits": (["event_id", "sensor_id", "arrival_s", "amplitude_db", "recorded",
              "amplitude_unclipped_db"], 1),
    "located": (["event_id", "status", "x_mm", "t0_s", "semi_axis1_95_mm", "origin_x_mm",
                 "distance_mm", "vp_m_s", "reason", "rejected_picks", "chi2"], 1),
    "summary": (["seed", "test.peak_deviatoric_mpa", "test.young_modulus_gpa",
                 "test.poisson_ratio", "ae.n_events", "ae.b_value.b", "sensors.share_located",
                 "pack.bulk_density_kg_m3"], 1),
    "mags": (["lower", "upper", "count"], 1),
    "table": (["sigma3_mpa", "q_peak_mpa", "e_gpa", "nu", "paper_q_peak_mpa", "ae_events",
               "mw_mode_bin"], 2),
    "ss2": (["step", "axial_strain", "deviatoric_stress_mpa"], 1),
    "loc": (["event_id", "status", "x_mm", "vp_m_s"], 1),
    "res": (["x_mm", "y_mm", "z_mm", "rms_error_mm", "predicted_semi_axis95_mm",
             "n_converged", "n_trials"], 1),
    "vfit": (["vp_m_s", "vp_sigma_m_s", "n_events", "n_picks"], 1),
    "bench": (["particles", "threads", "steps", "particle_steps_per_s", "wall_time_s"], 1),
    "runs": (["iteration", "label", "modulus_gpa", "resolution", "worst_q_error",
              "wall_time_s"], 1),
    "iterates": (["iteration", "x", "r", "converged"], 1),
    "trade": (["group", "label", "reference", "wall_time_s", "particle_steps", "q_peak_mpa",
               "e_gpa", "located_share"], 1),
}

LINE = re.compile(r"^(\w+)\s*=\s*(.+)$")


def readme_lines(path):
    text = open(path, encoding="utf-8").read()
    at = text.find("## " + HEADING)
    if at < 0:
        sys.exit(f"{path}: no section '## {HEADING}'")
    m = re.search(r"```python\n(.*?)```", text[at:], re.S)
    if not m:
        sys.exit(f"{path}: no ```python block under '## {HEADING}'")
    return m.group(1).splitlines()


def cross_check(env, failures):
    """The README's claim: summary.json's location-error quantiles are pandas' own (type 7), to
    the 4 decimals of located.csv's distance_mm."""
    if "located" not in env or "summary" not in env:
        return
    d = env["located"]
    d = d[d.status == "located"].distance_mm
    s = env["summary"].iloc[0]
    for q, key in [(0.5, "sensors.error_median_mm"), (0.9, "sensors.error_p90_mm")]:
        if len(d) == 0 or s[key] is None:
            continue
        if abs(d.quantile(q) - s[key]) > 1e-4:
            failures.append(f"located.distance_mm.quantile({q}) = {d.quantile(q)}, {key} = {s[key]}")
        else:
            print(f"quantile({q}) of the located events' distance_mm = {key}: {s[key]:.4f} mm")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("readme")
    ap.add_argument("--map", action="append", default=[], metavar="PREFIX=DIR",
                    help="rewrite paths starting with PREFIX/ to DIR/")
    ap.add_argument("--skip", action="append", default=[], metavar="NAME",
                    help="a README line whose file this run does not make")
    a = ap.parse_args()
    maps = [m.split("=", 1) for m in a.map]
    env = {}
    seen, failures, skipped = set(), [], []
    for raw in readme_lines(a.readme):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith("import "):
            exec(line, env)
            continue
        m = LINE.match(line)
        if not m:
            failures.append(f"not of the form `name = expression`: {line}")
            continue
        name, expr = m.group(1), m.group(2)
        seen.add(name)
        if name not in EXPECT:
            failures.append(f"{name}: no expectation in check_pandas.py for `{line}`")
            continue
        if name in a.skip:
            skipped.append(name)
            continue
        for prefix, folder in maps:
            expr = expr.replace(f'"{prefix}/', f'"{folder}/')
        try:
            df = eval(expr, env)
        except Exception as e:  # noqa: BLE001 (reported, then the check fails)
            failures.append(f"{name}: `{expr}` raised {type(e).__name__}: {e}")
            continue
        cols, min_rows = EXPECT[name]
        missing = [c for c in cols if c not in df.columns]
        if missing:
            failures.append(f"{name}: columns {missing} missing (has {list(df.columns)[:12]}...)")
        if len(df) < min_rows:
            failures.append(f"{name}: {len(df)} rows, expected at least {min_rows}")
        env[name] = df
        print(f"{name:9s} {len(df):6d} rows x {df.shape[1]:4d} columns  <- {expr}")
    cross_check(env, failures)
    for name in sorted(set(EXPECT) - seen):
        failures.append(f"{name}: expected by check_pandas.py but not in the README's block")
    for name in sorted(set(a.skip) - seen):
        failures.append(f"--skip {name}: no such line in the README's block")
    if skipped:
        print("not checked here (their files need minutes of runs):", ", ".join(skipped))
    if failures:
        print("\n".join(["FAILED:"] + failures))
        sys.exit(1)
    print(f"pandas: {len(seen) - len(skipped)} one-liners read their files")


if __name__ == "__main__":
    main()
