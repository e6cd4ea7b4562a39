#!/usr/bin/python3
"""Issue 15's serving rate: GET one path as fast as N keep-alive clients can for a few seconds
and print requests/s, bytes/s and the status counts. A benchmark, not a test (run it against a
Release server):

    build/release/server/smcsim --port 8080 --db /tmp/rate.db &
    tests/load/get_rate.py http://127.0.0.1:8080 --gzip        # posts a paper job, GETs its trace
    tests/load/get_rate.py http://127.0.0.1:8080 --path /v1/jobs/ID/trace --clients 8
"""
import argparse
import http.client
import json
import threading
import time
import urllib.parse


def paper_job(url) -> str:
    conn = http.client.HTTPConnection(url.hostname, url.port)
    conn.request("POST", "/v1/jobs", "{}", {"Content-Type": "application/json"})
    job = json.loads(conn.getresponse().read())["id"]
    deadline = time.time() + 30
    while time.time() < deadline:
        conn.request("GET", "/v1/jobs/" + job)
        if json.loads(conn.getresponse().read())["status"] == "succeeded":
            return job
        time.sleep(0.01)
    raise SystemExit("the paper job did not finish in 30 s")


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("url", nargs="?", default="http://127.0.0.1:8080")
    p.add_argument("--path")
    p.add_argument("--gzip", action="store_true", help="send Accept-Encoding: gzip")
    p.add_argument("--clients", type=int, default=4)
    p.add_argument("--seconds", type=float, default=10.0)
    a = p.parse_args()
    url = urllib.parse.urlparse(a.url)
    path = a.path or "/v1/jobs/" + paper_job(url) + "/trace"
    headers = {"Accept-Encoding": "gzip"} if a.gzip else {}
    lock = threading.Lock()
    counts, sizes = {}, []
    stop = time.time() + a.seconds

    def client() -> None:
        conn = http.client.HTTPConnection(url.hostname, url.port)
        n, size = 0, 0
        while time.time() < stop:
            conn.request("GET", path, headers=headers)
            r = conn.getresponse()
            body = r.read()
            with lock:
                counts[r.status] = counts.get(r.status, 0) + 1
            n += 1
            size += len(body)
        with lock:
            sizes.append(size)

    start = time.time()
    threads = [threading.Thread(target=client) for _ in range(a.clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    took = time.time() - start
    total = sum(counts.values())
    print(f"GET {path} ({'gzip' if a.gzip else 'identity'}), {a.clients} clients: "
          f"{total / took:.0f} requests/s, {sum(sizes) / took / 1e6:.1f} MB/s, "
          f"{sum(sizes) / max(total, 1) / 1e3:.1f} kB a response; " +
          ", ".join(f"{n} x {s}" for s, n in sorted(counts.items())))
    return 0 if set(counts) == {200} else 1


if __name__ == "__main__":
    raise SystemExit(main())
