#!/usr/bin/env python3
"""One line per `tandem verify sca --json` file: scenarios, mesh failures (within the
safety distance) and touching runs, sphere overlaps, the median and least closest mesh distance, and how many runs reached their
targets. Usage: scripts/verify-stats.py VERIFY.json...  (standard library only)."""
import json
import statistics
import sys


def stats(path):
    v = json.load(open(path))
    runs = [r["run"] for r in v["results"]]
    mesh = [r["mesh"] for r in runs if r.get("mesh")]
    line = {
        "file": path,
        "truth": v["summary"].get("truth", "spheres"),
        "scenarios": len(runs),
        "failures": v["summary"]["failures"],
        "sphere_overlaps": sum(1 for r in runs if r["collided"]),
        "reached": sum(1 for r in runs if r["reached"]),
    }
    if mesh:
        d = [m["min_distance"] for m in mesh]
        line.update(
            # Failures under the setup's safety distance, and actual touching.
            mesh_contacts=sum(1 for m in mesh if m["contact"]),
            mesh_touching=sum(1 for x in d if x <= 0.0),
            mesh_median_closest=round(statistics.median(d), 4),
            mesh_least=round(min(d), 4),
        )
    return line


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: verify-stats.py VERIFY.json...")
    for p in sys.argv[1:]:
        print(json.dumps(stats(p)))
