"""A small client for the smcsim HTTP API, standard library only (Python 3.8+).

    from smcsim_client import Client
    sim = Client("http://127.0.0.1:8080")            # token="..." when the server has --token
    job = sim.submit_job({"controller": {"tau0": 50, "boundary_layer": 0.1}})
    job = sim.wait_job(job["id"])                      # GET ?wait=, no polling loop
    print(job["metrics"]["rms_ee_error"])
    rows = sim.trace(job["id"], channels=["t", "q1", "tau1"])   # a list of dicts of floats,
                                                                # or a pandas DataFrame
    sim.plot(job["id"], "dashboard", "dashboard.svg")
    for event, data in sim.job_events(job["id"]):    # Server-Sent Events: state, status,
        print(event, data["status"])                  # progress, end

    sweep = sim.submit_sweep({"mode": "grid", "vary": {"/controller/tau0": [20, 50, 100]}})
    sweep = sim.wait_sweep(sweep["id"])
    points = sim.sweep_points(sweep["id"])
    sim.sweep_plot(sweep["id"], "rms_ee_error", "grid.svg", scale="log")

Tables (trace, sweep points) come as a pandas DataFrame when pandas can be imported, else as
a list of dicts; pass frame=False (or True) to choose. Every error answer of the server is
raised as ApiError with its RFC 9457 problem (status, detail, errors naming each field).
"""
import csv
import io
import json
import time
import urllib.error
import urllib.parse
import urllib.request

__all__ = ["ApiError", "Client"]

FINAL = ("succeeded", "failed", "canceled")


class ApiError(Exception):
    """An answer of 400 or more: `status`, and the server's problem (`detail`, `errors`)."""

    def __init__(self, status, problem, method, path, retry_after=None):
        self.status = status
        self.retry_after = retry_after  # seconds, when the server named them
        self.problem = problem if isinstance(problem, dict) else {}
        self.detail = self.problem.get("detail", "")
        self.errors = self.problem.get("errors", [])
        where = "; ".join(f"{e.get('path')}: {e.get('message')}" for e in self.errors
                          if isinstance(e, dict))
        super().__init__(f"{method} {path}: {status} {self.detail}" + (f" ({where})" if where
                                                                       else ""))


def _number(text):
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def _table(text, frame):
    rows = [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(io.StringIO(text))]
    if frame is False:
        return rows
    try:
        import pandas
    except ImportError:
        if frame:
            raise
        return rows
    return pandas.DataFrame(rows)


class Client:
    """The server at `url`; `token` for one started with --token (sent with every request, as
    --token-reads on needs)."""

    def __init__(self, url="http://127.0.0.1:8080", token=None, timeout=90.0):
        self.url = url.rstrip("/")
        self.token = token
        # Longer than the longest ?wait= (60 s), so that a wait is never cut short.
        self.timeout = timeout

    # --- HTTP ------------------------------------------------------------------------------

    def _open(self, method, path, query=None, body=None, headers=None):
        target = path + ("?" + urllib.parse.urlencode(query) if query else "")
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.url + target, data=data, method=method)
        if data is not None:
            request.add_header("Content-Type", "application/json")
        # Every request: a server with --token-reads on wants it on reads too, and one without
        # ignores it there.
        if self.token:
            request.add_header("Authorization", "Bearer " + self.token)
        for name, value in (headers or {}).items():
            request.add_header(name, value)
        try:
            return urllib.request.urlopen(request, timeout=self.timeout)
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                problem = json.loads(raw)
            except ValueError:
                problem = {"detail": raw.decode("utf-8", "replace")[:200]}
            retry = e.headers.get("Retry-After")
            raise ApiError(e.code, problem, method, target,
                           int(retry) if retry and retry.isdigit() else None) from None

    def request(self, method, path, query=None, body=None, headers=None):
        """One request; the answer's JSON (None for an empty body). A GET answered 503 with
        Retry-After (too many waiters) is retried after the seconds it names, up to 5 times."""
        for attempt in range(6):
            try:
                with self._open(method, path, query, body, headers) as r:
                    raw = r.read()
                return json.loads(raw) if raw else None
            except ApiError as e:
                if e.status != 503 or e.retry_after is None or attempt == 5 or method != "GET":
                    raise
                time.sleep(e.retry_after)

    def download(self, path, query=None):
        """The bytes of a GET (a plot, a CSV, a report)."""
        with self._open("GET", path, query) as r:
            return r.read()

    # --- jobs -------------------------------------------------------------------------------

    def submit_job(self, spec, idempotency_key=None):
        """POST /v1/jobs: the job as queued (202). `spec` is the job spec (schemas/job)."""
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else None
        return self.request("POST", "/v1/jobs", body=spec, headers=headers)

    def job(self, job_id):
        return self.request("GET", f"/v1/jobs/{job_id}")

    def wait_job(self, job_id, timeout=None):
        """The job once finished: GET ?wait=60 again until it is (or `timeout` seconds have
        passed: TimeoutError)."""
        return self._wait(f"/v1/jobs/{job_id}", timeout)

    def job_events(self, job_id):
        """The job's Server-Sent Events as (event, data) pairs: `state` first, `status` and
        `progress` as it runs, `end` (with its metrics) last; the iterator stops after `end`
        (or when the server closes the stream)."""
        return self._events(f"/v1/jobs/{job_id}/events")

    def metrics(self, job_id):
        """The metrics of a finished job (None while it has none)."""
        return self.job(job_id)["metrics"]

    def trace(self, job_id, channels=None, t0=None, t1=None, every=None, frame=None):
        """The trace as CSV, parsed: one row per sample, keyed by the CSV header (t_s,
        q1_rad, ...: each channel with its unit); a DataFrame when pandas is importable."""
        return _table(self._csv(f"/v1/jobs/{job_id}/trace", channels, t0, t1, every), frame)

    def plot(self, job_id, kind, dest, **query):
        """Saves a plot of a job (workspace, joints, errors, torques, sliding, phase,
        spectrum, dashboard) as SVG to `dest`; query: width, height, scale, t0, t1."""
        return self._save(f"/v1/jobs/{job_id}/plots/{kind}.svg", query, dest)

    def delete_job(self, job_id):
        """Cancels a queued or running job (its state), deletes a finished one (None)."""
        return self.request("DELETE", f"/v1/jobs/{job_id}")

    def bounds(self, **body):
        """POST /v1/bounds: the sufficient tau0 (tau0_min) and the bounds behind it."""
        return self.request("POST", "/v1/bounds", body=body)

    # --- sweeps -----------------------------------------------------------------------------

    def submit_sweep(self, spec, idempotency_key=None):
        """POST /v1/sweeps (grid, random, search or optimize; schemas/sweep)."""
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else None
        return self.request("POST", "/v1/sweeps", body=spec, headers=headers)

    def sweep(self, sweep_id, best=None):
        return self.request("GET", f"/v1/sweeps/{sweep_id}", {"best": best} if best else None)

    def wait_sweep(self, sweep_id, timeout=None):
        """The sweep once finished (its `result` for a search or a study)."""
        return self._wait(f"/v1/sweeps/{sweep_id}", timeout)

    def sweep_events(self, sweep_id):
        """As job_events, for a sweep: `progress` carries {done, total, fraction} and counts."""
        return self._events(f"/v1/sweeps/{sweep_id}/events")

    def sweep_points(self, sweep_id, frame=None):
        """Every point: its values (one column per parameter) and metrics."""
        return _table(self.download(f"/v1/sweeps/{sweep_id}/points", {"format": "csv"})
                      .decode("utf-8"), frame)

    def sweep_plot(self, sweep_id, metric, dest, **query):
        """Saves a sweep plot (a metric, or convergence, pareto, designs for a study)."""
        return self._save(f"/v1/sweeps/{sweep_id}/plots/{metric}.svg", query, dest)

    def delete_sweep(self, sweep_id):
        return self.request("DELETE", f"/v1/sweeps/{sweep_id}")

    # --- internals ----------------------------------------------------------------------------

    def _wait(self, path, timeout):
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = 60 if deadline is None else int(min(60, deadline - time.monotonic()))
            if left < 1:
                raise TimeoutError(f"{path} has not finished within {timeout} s")
            state = self.request("GET", path, {"wait": left})
            if state["status"] in FINAL:
                return state

    def _events(self, path):
        with self._open("GET", path, headers={"Accept": "text/event-stream"}) as r:
            name, data = None, []
            for raw in r:
                line = raw.decode("utf-8").rstrip("\r\n")
                if line == "":
                    if name is not None:
                        yield name, json.loads("".join(data))
                        if name == "end":
                            return
                    name, data = None, []
                elif line.startswith("event:"):
                    name = line[6:].strip()
                elif line.startswith("data:"):
                    data.append(line[5:].lstrip())

    def _csv(self, path, channels, t0, t1, every):
        query = {"format": "csv"}
        if channels:
            query["channels"] = ",".join(channels)
        for key, value in (("t0", t0), ("t1", t1), ("every", every)):
            if value is not None:
                query[key] = value
        return self.download(path, query).decode("utf-8")

    def _save(self, path, query, dest):
        body = self.download(path, query or None)
        with open(dest, "wb") as f:
            f.write(body)
        return dest
