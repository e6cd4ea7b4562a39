#!/usr/bin/python3
"""Issue 7's burst: 5,000 POSTs of the paper scenario as fast as 8 clients can send them, then
the queue depth once a second for 60 s; every accepted job must end succeeded, every refused
one must be a 503 with Retry-After. A benchmark, not a test (run it against a Release server):

    build/release/server/smcsim --port 8080 --db /tmp/burst.db &
    tests/load/burst.py http://127.0.0.1:8080

Sustained throughput (issue 15: jobs run and stored with their traces, jobs/s from the first
post until the queue is empty): start the server with --queue-limit 100000 and give a total,

    tests/load/burst.py http://127.0.0.1:8080 20000
"""
import http.client
import json
import sys
import threading
import time
import urllib.parse

TOTAL, CLIENTS, WATCH_SECONDS = 5000, 8, 120


def main() -> int:
    global TOTAL
    url = urllib.parse.urlparse(sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8080")
    if len(sys.argv) > 2:
        TOTAL = int(sys.argv[2])
    lock = threading.Lock()
    counts, accepted, bad_503 = {}, [], 0
    remaining = [TOTAL]

    def client() -> None:
        nonlocal bad_503
        conn = http.client.HTTPConnection(url.hostname, url.port)
        while True:
            with lock:
                if remaining[0] == 0:
                    return
                remaining[0] -= 1
            conn.request("POST", "/v1/jobs", '{"name": "burst"}',
                         {"Content-Type": "application/json"})
            r = conn.getresponse()
            body = r.read()
            with lock:
                counts[r.status] = counts.get(r.status, 0) + 1
                if r.status == 202:
                    accepted.append(json.loads(body)["id"])
                elif r.status == 503 and not r.getheader("Retry-After"):
                    bad_503 += 1

    def depth() -> int:
        conn = http.client.HTTPConnection(url.hostname, url.port)
        conn.request("GET", "/metrics")
        for line in conn.getresponse().read().decode().splitlines():
            if line.startswith("smcsim_queue_depth "):
                return int(line.split()[1])
        return -1

    start = time.time()
    threads = [threading.Thread(target=client) for _ in range(CLIENTS)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    posted = time.time() - start
    print(f"{TOTAL} posts in {posted:.1f} s: " +
          ", ".join(f"{n} x {s}" for s, n in sorted(counts.items())) +
          f"; 503 without Retry-After: {bad_503}")
    samples = []
    for second in range(WATCH_SECONDS):
        samples.append(depth())
        if samples[-1] == 0:
            break
        time.sleep(1)
    drained = time.time() - start
    print("queue depth each second after the burst: " + " ".join(map(str, samples)))
    conn = http.client.HTTPConnection(url.hostname, url.port)
    lost = 0
    for job_id in accepted:
        conn.request("GET", "/v1/jobs/" + job_id)
        if json.loads(conn.getresponse().read())["status"] != "succeeded":
            lost += 1
    print(f"accepted {len(accepted)}, not succeeded {lost}; queue empty "
          f"{drained:.1f} s after the first post ({len(accepted) / drained:.0f} jobs/s)")
    return 1 if lost or bad_503 or samples[-1] != 0 else 0


if __name__ == "__main__":
    sys.exit(main())
