"""Digests of the JRC reference's full comparison outputs, for tests/test_reference_rows.py.

The reference (ec-jrc/JRC-FSM) is not part of this project.  Run it on its own, write one row per
scenario (columns as in jrc_cut_in_sample.csv; cut-out and car-following with their own
columns, see the docstrings below), then:

    python tests/data/make_reference_digests.py full_cut_in.csv full_cut_out.csv \
        full_car_following.csv > tests/data/jrc_reference_digests.json

Every row enters a digest in the reference's loop order, so a digest match means every row
matches (crash flags and types exactly, minimum 2-D TTC to 1e-9 via rounding to 9 decimals).
"""

from __future__ import annotations

import csv
import hashlib
import json
import sys


def digest(values: list[str]) -> str:
    return hashlib.sha256("\n".join(values).encode()).hexdigest()


def ttc_text(x: str) -> str:
    return f"{float(x):.9f}"


def main(cut_in: str, cut_out: str, car_following: str) -> dict:
    out: dict = {"cut_in": {}, "cut_out": {}, "car_following": {}}
    groups: dict = {}
    with open(cut_in) as fh:
        for r in csv.DictReader(fh):
            key = f"{r['speed_range']}/{r['model']}"
            g = groups.setdefault(key, {"keys": [], "crash": [], "ttc": [], "fuzzy": []})
            g["keys"].append((float(r["ego_kmh"]), float(r["cut_kmh"]), float(r["long_dist"]),
                              int(r["lat_vel_index"])))
            g["crash"].append(f"{r['crash']},{r['crash_type']}")
            g["ttc"].append(ttc_text(r["min_ttc"]))
            if r["max_pfs"]:
                g["fuzzy"].append(f"{float(r['max_pfs']):.12f},{float(r['max_cfs']):.12f}")
    for key, g in groups.items():
        order = sorted(range(len(g["keys"])), key=lambda i: g["keys"][i])
        entry = {
            "n": len(order),
            "crashes": sum(1 for c in g["crash"] if c.startswith("True")),
            "crash_digest": digest([g["crash"][i] for i in order]),
            "ttc_digest": digest([g["ttc"][i] for i in order]),
        }
        if g["fuzzy"]:
            entry["fuzzy_digest"] = digest([g["fuzzy"][i] for i in order])
        out["cut_in"][key] = entry
    for name, path, cols in (("cut_out", cut_out, ("speed_kmh", "front_distance", "lat_vel_index")),
                             ("car_following", car_following, ("max_dec_index", "speed_kmh"))):
        rows: dict = {}
        with open(path) as fh:
            for r in csv.DictReader(fh):
                rows.setdefault(r["model"], []).append(r)
        for model, rs in rows.items():
            rs.sort(key=lambda r: tuple(float(r[c]) for c in cols))
            entry = {"n": len(rs), "crashes": sum(r["crash"] == "True" for r in rs),
                     "crash_digest": digest([r["crash"] for r in rs])}
            if name == "cut_out":
                entry["leader_crashes"] = sum(r["crash_front"] == "True" for r in rs)
                entry["leader_crash_digest"] = digest([r["crash_front"] for r in rs])
            out[name][model] = entry
    return out


if __name__ == "__main__":
    print(json.dumps(main(*sys.argv[1:4]), indent=1, sort_keys=True))
