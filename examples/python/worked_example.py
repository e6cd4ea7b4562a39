#!/usr/bin/env python3
"""The README's worked example with the Python client: how much tau0 does the paper's circle
really need for 5 mm RMS tip error?

1. One job, the walk-through's (the paper's scenario with a boundary layer), followed live
   through its Server-Sent Events; its metrics, its trace as a table and its dashboard.
2. The sufficient tau0 (tau0_min, no simulation).
3. The search sweep of the worked example: the smallest tau0 in [5, 200] N·m that meets
   rms_ee_error <= 5 mm, and the plot of its bisection steps.
4. With --grid, the 41-point log grid over 5 to 500 N·m, its plot and its points.

    python3 examples/python/worked_example.py [--url http://127.0.0.1:8080] [--out DIR] [--grid]

Exit status 0 when every step ran and the answers hold what the README says of them.
"""
import argparse
import os
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from smcsim_client import Client  # noqa: E402

WALKTHROUGH_JOB = {"name": "paper, phi = 0.1",
                   "controller": {"type": "unit_vector", "tau0": 50, "boundary_layer": 0.1}}
SEARCH = {"name": "tau0 needed", "mode": "search", "param": "/controller/tau0",
          "range": [5, 200], "metric": "rms_ee_error", "target": 0.005}
GRID = {"name": "tau0 grid", "mode": "grid",
        "vary": {"/controller/tau0": {"from": 5, "to": 500, "steps": 41, "scale": "log"}}}


def check(condition, what):
    if not condition:
        raise SystemExit(f"worked_example: {what}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--url", default="http://127.0.0.1:8080")
    parser.add_argument("--token", default=os.environ.get("SMCSIM_TOKEN"))
    parser.add_argument("--out", default=".", help="where the SVG plots go (default .)")
    parser.add_argument("--grid", action="store_true", help="also run the 41-point grid")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sim = Client(args.url, token=args.token)

    # 1. One job, followed live.
    job = sim.submit_job(WALKTHROUGH_JOB)
    print(f"job {job['id']}: {job['status']}")
    events = []
    for event, data in sim.job_events(job["id"]):
        events.append(event)
        if event == "progress":
            print(f"  progress {data['progress']:.0%}")
        else:
            print(f"  {event}: {data['status']}")
    check(events[0] == "state" and events[-1] == "end", f"events {events}")
    job = sim.wait_job(job["id"])  # finished already: answers at once
    check(job["status"] == "succeeded", f"the job {job['status']}")
    m = job["metrics"]
    print(f"rms_ee_error {m['rms_ee_error'] * 1e3:.2f} mm, max_abs_tau {m['max_abs_tau']:.1f} N·m")
    rows = sim.trace(job["id"], channels=["t", "q1", "q2", "tau1", "tau2"])
    n = len(rows)
    first = rows.iloc[0].to_dict() if hasattr(rows, "iloc") else rows[0]
    print(f"trace: {n} samples, columns {', '.join(first)}; first {first}")
    check(n == 5001, f"{n} samples, not 5001")
    check(list(first) == ["t_s", "q1_rad", "q2_rad", "tau1_N_m", "tau2_N_m"], f"columns {first}")
    print("saved", sim.plot(job["id"], "dashboard", out / "dashboard.svg"))

    # 2. What the sufficient condition asks for.
    bounds = sim.bounds()
    print(f"sufficient tau0_min = {bounds['tau0_min']:.1f} N·m")

    # 3. What simulation says is enough.
    sweep = sim.submit_sweep(SEARCH)
    sweep = sim.wait_sweep(sweep["id"])
    check(sweep["status"] == "succeeded", f"the search {sweep['status']}: {sweep.get('error')}")
    r = sweep["result"]
    print(f"search: tau0 = {r['value']:.1f} N·m gives rms_ee_error = {r['metric_value'] * 1e3:.2f}"
          f" mm after {r['evaluations']} simulations: {r['value'] / r['tau0_min']:.0%} of the "
          f"sufficient {r['tau0_min']:.1f}")
    check(5 < r["value"] < 200 and r["metric_value"] <= 0.005, f"result {r}")
    check(r["value"] < r["tau0_min"], "the search needs more than the sufficient bound")
    print("saved", sim.sweep_plot(sweep["id"], "rms_ee_error", out / "sweep_tau0_search.svg"))

    # 4. The grid behind it.
    if args.grid:
        grid = sim.wait_sweep(sim.submit_sweep(GRID)["id"])
        points = sim.sweep_points(grid["id"])
        print(f"grid: {len(points)} points")
        print("saved", sim.sweep_plot(grid["id"], "rms_ee_error", out / "sweep_tau0_grid.svg",
                                      scale="log"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
