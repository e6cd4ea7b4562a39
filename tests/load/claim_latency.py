#!/usr/bin/python3
"""Claim latency and sweep throughput of a running server (issue 16's figures, docs/performance.md).

    tests/load/claim_latency.py http://127.0.0.1:8080 [N]

Claim latency: N (default 200) short jobs posted one at a time to an idle server; for each,
started_at - created_at as the server recorded them (its own clock, millisecond resolution).
Then a 1,000-point tau0 grid sweep, timed from its POST until it has finished (?wait=, no
polling loop). A benchmark, not a test: run it against a Release server.
"""
import json, sys, time, urllib.request, datetime, statistics
url = sys.argv[1]
n = int(sys.argv[2]) if len(sys.argv) > 2 else 200
def req(method, path, body=None):
    data = json.dumps(body).encode() if body is not None else None
    r = urllib.request.Request(url + path, data=data, method=method,
                               headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(r, timeout=120) as resp:
        return json.loads(resp.read())
def ts(s):
    return datetime.datetime.strptime(s, "%Y-%m-%dT%H:%M:%S.%fZ")
lat = []
for i in range(n):
    j = req("POST", "/v1/jobs", {"simulation": {"duration": 0.5}, "trajectory": {"period": 0.5}})
    j = req("GET", "/v1/jobs/" + j["id"] + "?wait=30")
    lat.append((ts(j["started_at"]) - ts(j["created_at"])).total_seconds() * 1000)
lat.sort()
print(f"claim latency over {n} jobs: p50 {statistics.median(lat):.1f} ms, p99 {lat[int(0.99*(n-1))]:.1f} ms, max {lat[-1]:.1f} ms")
t0 = time.time()
s = req("POST", "/v1/sweeps", {"mode": "grid", "vary": {"/controller/tau0": {"from": 10, "to": 500, "steps": 1000, "scale": "log"}}})
while True:
    s = req("GET", "/v1/sweeps/" + s["id"] + "?wait=30")
    if s["status"] not in ("queued", "running"):
        break
dt = time.time() - t0
print(f"1000-point sweep: {s['status']} in {dt:.2f} s = {1000/dt:.0f} points/s")
