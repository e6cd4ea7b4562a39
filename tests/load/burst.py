#!/usr/bin/python3
"""Issue 7's burst: 5,000 POSTs of the paper scenario as fast as 8 clients can send them, then
the queue depth once a second for 60 s; every accepted job must end succeeded, every refused
one must be a 503 with Retry-After. A benchmark, not a test (run it against a Release server):

    build/release/server/smcsim --port 8080 --db /tmp/burst.db &
    tests/load/burst.py http://127.0.0.1:8080

Sustained throughput (issue 15: jobs run and stored with their traces, jobs/s from the first
post until the last accepted job has finished): start the server with --queue-limit 100000 and
give a total,

    tests/load/burst.py http://127.0.0.1:8080 20000

The load tool shares the machine with the server, so it is kept lean: each client sends one
pre-built request on a raw keep-alive socket and reads only the status line, two headers and
the body (http.client cost 0.47 ms of CPU a job, about a seventh of what the server spends on
it), and the end of the run is read off /metrics every 50 ms (a once-a-second queue depth
overstated the time by up to a second).
"""
import http.client
import json
import socket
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

    body = b'{"name": "burst"}'
    request = (f"POST /v1/jobs HTTP/1.1\r\nHost: {url.hostname}:{url.port}\r\n"
               f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
               ).encode() + body

    def post(sock: socket.socket, pending: bytes):
        """One POST on `sock`; returns (status, has Retry-After, body, unread bytes, closes)."""
        sock.sendall(request)
        while b"\r\n\r\n" not in pending:
            chunk = sock.recv(65536)
            if not chunk:
                raise ConnectionError("the server closed the connection")
            pending += chunk
        head, _, rest = pending.partition(b"\r\n\r\n")
        lines = head.split(b"\r\n")
        status = int(lines[0].split()[1])
        length, retry_after, closes = 0, False, False
        for line in lines[1:]:
            name, _, value = line.partition(b":")
            name = name.strip().lower()
            if name == b"content-length":
                length = int(value)
            elif name == b"retry-after":
                retry_after = True
            elif name == b"connection" and value.strip().lower() == b"close":
                closes = True
        while len(rest) < length:
            chunk = sock.recv(65536)
            if not chunk:
                raise ConnectionError("the server closed the connection mid-body")
            rest += chunk
        return status, retry_after, rest[:length], rest[length:], closes

    def client() -> None:
        nonlocal bad_503
        sock, pending = socket.create_connection((url.hostname, url.port)), b""
        mine = []
        while True:
            with lock:
                if remaining[0] == 0:
                    break
                remaining[0] -= 1
            status, retry_after, reply, pending, closes = post(sock, pending)
            if closes:
                sock.close()
                sock, pending = socket.create_connection((url.hostname, url.port)), b""
            with lock:
                counts[status] = counts.get(status, 0) + 1
                if status == 503 and not retry_after:
                    bad_503 += 1
            if status == 202:
                mine.append(reply)
        sock.close()
        ids = [json.loads(reply)["id"] for reply in mine]
        with lock:
            accepted.extend(ids)

    def gauges() -> tuple:
        """(queue depth, jobs finished by this process) from /metrics."""
        conn = http.client.HTTPConnection(url.hostname, url.port)
        conn.request("GET", "/metrics")
        depth, finished = -1, 0
        for line in conn.getresponse().read().decode().splitlines():
            if line.startswith("smcsim_queue_depth "):
                depth = int(line.split()[1])
            elif line.startswith("smcsim_jobs_finished_total{"):
                finished += int(line.split()[1])
        conn.close()
        return depth, finished

    finished_before = gauges()[1]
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
    # Jobs finished before the burst (a server that ran others) do not count towards this one.
    samples, drained, next_sample = [], None, time.time()
    deadline = time.time() + WATCH_SECONDS
    while time.time() < deadline:
        depth, finished = gauges()
        if time.time() >= next_sample:
            samples.append(depth)
            next_sample += 1.0
        if depth == 0 and finished - finished_before >= len(accepted):
            drained = time.time() - start
            samples.append(0)
            break
        time.sleep(0.05)
    if drained is None:
        drained = time.time() - start
    print("queue depth each second after the burst: " + " ".join(map(str, samples)))
    conn = http.client.HTTPConnection(url.hostname, url.port)
    lost = 0
    for job_id in accepted:
        conn.request("GET", "/v1/jobs/" + job_id)
        if json.loads(conn.getresponse().read())["status"] != "succeeded":
            lost += 1
    print(f"accepted {len(accepted)}, not succeeded {lost}; all finished "
          f"{drained:.2f} s after the first post ({len(accepted) / drained:.0f} jobs/s)")
    return 1 if lost or bad_503 or samples[-1] != 0 else 0


if __name__ == "__main__":
    sys.exit(main())
