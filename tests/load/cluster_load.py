#!/usr/bin/python3
"""Issue 16's throughput and claim latency, for one node or several on one database. A
benchmark, not a test: run it against Release servers (README, "Running a cluster").

    tests/load/cluster_load.py [--latency-only] http://127.0.0.1:18081 [http://127.0.0.1:18082 ...]

Start the nodes with --queue-limit above JOBS: the clients post faster than two cores run paper
jobs, and a refused POST is not retried (it is reported, and left out of jobs/s).

Three phases, each on idle servers:
- jobs/s: JOBS paper jobs posted by 8 clients spread round-robin over the nodes, from the first
  post until the database counts them all succeeded (any node's /metrics: smcsim_jobs is the
  database's count);
- points/s: a 1,000-point grid of the paper scenario, from its POST until it has succeeded
  (?wait=);
- claim latency: LATENCY jobs posted one at a time (each waited for), round-robin over the
  nodes, with every worker idle: started_at - created_at (the server's clock, ms), which is the
  insert's commit, the wake-up (on another node: NOTIFY) and the claim. --latency-only runs
  this phase alone, on a database the other two have not just filled.
"""
import http.client
import json
import sys
import threading
import time
import urllib.parse
from datetime import datetime

JOBS, LATENCY, CLIENTS = 2000, 1000, 8
PAPER = b'{"name": "load"}'


def connect(url):
    u = urllib.parse.urlparse(url)
    return http.client.HTTPConnection(u.hostname, u.port, timeout=60)


def request(conn, method, path, body=None):
    headers = {"Content-Type": "application/json"} if body is not None else {}
    conn.request(method, path, body=body, headers=headers)
    r = conn.getresponse()
    return r.status, r.read()


def succeeded(url):
    conn = connect(url)
    _, text = request(conn, "GET", "/metrics")
    for line in text.decode().splitlines():
        if line.startswith('smcsim_jobs{status="succeeded"} '):
            return int(line.split()[-1])
    return 0


def stamp(text):
    return datetime.strptime(text, "%Y-%m-%dT%H:%M:%S.%fZ").timestamp()


def jobs_per_second(urls):
    before = succeeded(urls[0])
    remaining = [JOBS]
    lock = threading.Lock()
    failures = []

    def client(k):
        conn = connect(urls[k % len(urls)])
        while True:
            with lock:
                if remaining[0] == 0:
                    return
                remaining[0] -= 1
            status, body = request(conn, "POST", "/v1/jobs", PAPER)
            if status != 202:
                failures.append((status, body[:200]))

    start = time.monotonic()
    threads = [threading.Thread(target=client, args=(k,)) for k in range(CLIENTS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    while succeeded(urls[0]) < before + JOBS - len(failures):
        time.sleep(0.02)
    elapsed = time.monotonic() - start
    if failures:
        # The rate is of the jobs that ran; start the nodes with --queue-limit above JOBS.
        print(f"  {len(failures)} POSTs refused, first: {failures[0]}")
    return (JOBS - len(failures)) / elapsed


def post_and_wait(conn, kind, body):
    """POST /v1/{kind} (jobs or sweeps), then GET it with ?wait= until it has finished."""
    status, text = request(conn, "POST", f"/v1/{kind}", body)
    assert status == 202, text
    rid = json.loads(text)["id"]
    while True:
        _, text = request(conn, "GET", f"/v1/{kind}/{rid}?wait=10")
        r = json.loads(text)
        if r["status"] in ("succeeded", "failed", "canceled"):
            assert r["status"] == "succeeded", r
            return r


def points_per_second(urls):
    sweep = json.dumps({"mode": "grid", "base": {}, "vary": {
        "/controller/tau0": {"from": 10, "to": 400, "steps": 25, "scale": "log"},
        "/controller/boundary_layer": {"from": 0, "to": 0.5, "steps": 40}}}).encode()
    start = time.monotonic()
    post_and_wait(connect(urls[0]), "sweeps", sweep)
    return 1000 / (time.monotonic() - start)


def claim_latencies(urls):
    out = []
    conns = [connect(u) for u in urls]
    for i in range(LATENCY):
        job = post_and_wait(conns[i % len(conns)], "jobs", PAPER)
        out.append(1000 * (stamp(job["started_at"]) - stamp(job["created_at"])))
    out.sort()
    return out


def main():
    args = sys.argv[1:]
    latency_only = "--latency-only" in args
    urls = [a for a in args if a != "--latency-only"] or ["http://127.0.0.1:8080"]
    print(f"nodes: {len(urls)}")
    if not latency_only:
        print(f"jobs/s ({JOBS} paper jobs, {CLIENTS} clients): {jobs_per_second(urls):.0f}")
        print(f"sweep points/s (1,000-point grid): {points_per_second(urls):.0f}")
    lat = claim_latencies(urls)
    pick = lambda q: lat[min(len(lat) - 1, int(q * len(lat)))]
    print(f"claim latency over {len(lat)} jobs, ms (1 ms resolution): "
          f"p50 {pick(0.5):.0f}, p90 {pick(0.9):.0f}, p99 {pick(0.99):.0f}, max {lat[-1]:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
