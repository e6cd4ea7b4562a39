#!/usr/bin/python3
"""Black-box contract test: a running smcsim against its OpenAPI document.

For every operation of schemas/openapi.json it sends valid requests and invalid ones (bad and
unknown query parameters, bad and unknown path ids, bad bodies and transports, a missing token,
repeated Idempotency-Keys, If-None-Match with the ETag), and checks each answer against the
document: the status is declared for the operation, the Content-Type is a declared media type,
JSON bodies (application/json and application/problem+json) validate against the declared
schema (Debian's python3-jsonschema, draft 2020-12), required declared headers are present and
declared headers match their schema; valid requests get 2xx, invalid ones 4xx. Bad query values
are derived from the parameters' schemas in the document (enums, integer ranges), so a
parameter added to the document is exercised without a change here. It creates a job, a
two-point grid, a four-simulation robust study, a long job and sweep it cancels, and deletes
them all at the end.

Usage:
  contract_test.py --url http://host:port [--token TOKEN] [--proxy] [--max-body BYTES]
      a running server (the Docker image, one behind nginx: --proxy), TOKEN when it runs
      with --token (default: $SMCSIM_TOKEN)
  contract_test.py --binary PATH/smcsim [--db DB]
      starts PATH on a free 127.0.0.1 port with a temporary --db (and --token,
      --max-queued-simulations 50 so that admission refuses a sweep, --max-waiters 1 and
      --max-event-streams 1 so that a second waiter or stream is refused), stops it after;
      also checks the 503s of a draining server. --db DB (a path or a database URL such as
      postgresql:///NAME?host=...) is passed instead of the temporary one. Without --db and
      with SMCSIM_TEST_PG=<socketdir>:<port> set (ctest's Pg.* runs), a fresh PostgreSQL
      database is created there with psql and used, with the URL format of
      tests/api/harness.cpp's test_db()
  contract_test.py --self-test (--binary PATH | --url URL ...)
      the checker must catch tampered copies of the document: exchanges with the server
      are made once, then checked against the document and against copies with a status
      removed, a schema changed (a required property the server never sends, a type), a
      media type or a required header changed; fails unless every tampering is caught
Prints one line per failure (operation, request, reason) and a summary. Exit status: 0 when
every check passed, 1 on any failure, 2 on a usage or setup error.
"""
import argparse
import copy
import dataclasses
import gzip
import http.client
import json
import os
import pathlib
import re
import secrets
import signal
import subprocess
import sys
import tempfile
import time
import urllib.parse
import xml.etree.ElementTree

import jsonschema

HERE = pathlib.Path(__file__).resolve().parent
DEFAULT_DOCUMENT = HERE.parent.parent / "schemas" / "openapi.json"
# The largest --max-body the server accepts (server/config.cpp) plus one: refused by any server.
ABOVE_ANY_MAX_BODY = (64 << 20) + 1
# server/config.cpp: --max-body default.
DEFAULT_MAX_BODY = 1048576
UNKNOWN_PARAMETER = "contract_unknown"
REQUEST_TIMEOUT = 60.0


# --- the document ------------------------------------------------------------------------------

@dataclasses.dataclass
class Operation:
    op_id: str
    method: str
    path: str
    spec: dict
    params: list  # resolved Parameter objects, path-level ones first

    def param(self, name, where):
        for p in self.params:
            if p["name"] == name and p["in"] == where:
                return p
        return None

    def query_params(self):
        return [p for p in self.params if p["in"] == "query"]

    def secured(self):
        return any("bearer" in req for req in self.spec.get("security", []))


class Document:
    """schemas/openapi.json (or a copy) with the *.schema.json files beside it, resolved offline:
    a $ref resolves against the document's file URI, or a schema's $id."""

    def __init__(self, path):
        self.path = pathlib.Path(path).resolve()
        self.doc = json.loads(self.path.read_text())
        self.uri = self.path.as_uri()
        self.schema_files = {}
        self.store = {self.uri: self.doc}
        for p in sorted(self.path.parent.glob("*.schema.json")):
            schema = json.loads(p.read_text())
            self.schema_files[p.name] = schema
            self.store[p.as_uri()] = schema
            if "$id" in schema:
                self.store[schema["$id"]] = schema
        self.operations = {}
        for path, item in self.doc.get("paths", {}).items():
            common = item.get("parameters", [])
            for method in ("get", "put", "post", "delete", "patch", "head", "options"):
                if method not in item:
                    continue
                op = item[method]
                merged = {}
                for p in common + op.get("parameters", []):
                    p = self.deref(p)
                    merged[(p["name"], p["in"])] = p
                self.operations[op["operationId"]] = Operation(
                    op["operationId"], method.upper(), path, op, list(merged.values()))

    def deref(self, obj):
        seen = 0
        while isinstance(obj, dict) and isinstance(obj.get("$ref"), str) and \
                obj["$ref"].startswith("#/") and seen < 20:
            obj = self.pointer(obj["$ref"][1:])
            seen += 1
        return obj

    def pointer(self, ptr):
        node = self.doc
        for part in ptr.split("/")[1:]:
            part = part.replace("~1", "/").replace("~0", "~")
            node = node[int(part)] if isinstance(node, list) else node[part]
        return node

    def validate(self, schema, instance):
        resolver = jsonschema.RefResolver(self.uri, self.doc, store=self.store)
        validator = jsonschema.Draft202012Validator(
            schema, resolver=resolver, format_checker=jsonschema.FormatChecker())
        out = []
        for e in sorted(validator.iter_errors(instance), key=lambda e: list(e.absolute_path)):
            where = "".join("/" + str(p) for p in e.absolute_path) or "/"
            out.append(f"{where}: {shorten(e.message, 160)}")
        return out


def shorten(text, limit):
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


# --- HTTP --------------------------------------------------------------------------------------

@dataclasses.dataclass
class Reply:
    status: int
    headers: list  # (name, value) in order
    body: bytes    # after Content-Encoding is undone
    encoding_error: str = ""

    def header(self, name):
        for k, v in self.headers:
            if k.lower() == name.lower():
                return v
        return None

    def json(self):
        try:
            return json.loads(self.body)
        except ValueError:
            return None


class Client:
    def __init__(self, url, token):
        u = urllib.parse.urlsplit(url)
        if u.scheme != "http" or not u.hostname:
            raise SystemExit(f"contract_test: --url must be http://host:port, got {url!r}")
        self.host = u.hostname
        self.port = u.port or 80
        self.prefix = u.path.rstrip("/")
        self.token = token

    def send(self, method, target, headers, body):
        conn = http.client.HTTPConnection(self.host, self.port, timeout=REQUEST_TIMEOUT)
        try:
            conn.putrequest(method, self.prefix + target, skip_accept_encoding=True)
            names = {k.lower() for k, _ in headers}
            for k, v in headers:
                conn.putheader(k, v)
            if body is not None and "content-length" not in names:
                conn.putheader("Content-Length", str(len(body)))
            conn.putheader("Connection", "close")
            conn.endheaders(body)
            return self._read(conn.getresponse())
        finally:
            conn.close()

    def open_pending(self, target):
        """A GET sent on a socket of its own and left unread (the caller closes it)."""
        import socket
        sock = socket.create_connection((self.host, self.port), timeout=REQUEST_TIMEOUT)
        auth = f"Authorization: Bearer {self.token}\r\n" if self.token else ""
        sock.sendall(f"GET {self.prefix + target} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n"
                     f"{auth}Connection: close\r\n\r\n".encode())
        return sock

    def gauge(self, name):
        """A gauge of GET /metrics, or None."""
        auth = [("Authorization", f"Bearer {self.token}")] if self.token else []
        r = self.send("GET", "/metrics", auth, None)
        m = re.search(rf"^{re.escape(name)} (\d+)$", r.body.decode("utf-8", "replace"), re.M)
        return int(m.group(1)) if m else None

    def send_raw(self, method, target, header_lines, payload=b""):
        """A request written byte for byte (chunked bodies, no or huge Content-Length)."""
        import socket
        sock = socket.create_connection((self.host, self.port), timeout=REQUEST_TIMEOUT)
        try:
            head = f"{method} {self.prefix + target} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n"
            head += "".join(f"{line}\r\n" for line in header_lines) + "Connection: close\r\n\r\n"
            sock.sendall(head.encode() + payload)
            response = http.client.HTTPResponse(sock, method=method)
            response.begin()
            return self._read(response)
        finally:
            sock.close()

    @staticmethod
    def _read(response):
        raw = response.read()
        reply = Reply(response.status, list(response.getheaders()), raw)
        if (reply.header("Content-Encoding") or "").lower() == "gzip":
            try:
                reply.body = gzip.decompress(raw)
            except (OSError, EOFError) as e:
                reply.encoding_error = f"Content-Encoding gzip but the body does not gunzip: {e}"
        return reply


# --- exchanges and their checks ----------------------------------------------------------------

OK = "2xx"
BAD = "4xx"


@dataclasses.dataclass
class Exchange:
    op: str
    label: str
    expect: object  # OK, BAD or a frozenset of statuses
    reply: Reply = None
    error: str = ""
    extras: list = dataclasses.field(default_factory=list)  # (check(reply, doc), doc_dependent)
    proxied: bool = False  # answered by a reverse proxy in front (--proxy): only the status class


def expectation_text(expect):
    if expect in (OK, BAD):
        return expect
    return " or ".join(str(s) for s in sorted(expect))


def meets(expect, status):
    if expect == OK:
        return 200 <= status < 300
    if expect == BAD:
        return 400 <= status < 500
    return status in expect


def declared_key(responses, status):
    for key in (str(status), f"{status // 100}XX", f"{status // 100}xx"):
        if key in responses:
            return key
    return None


def media_of(content_type):
    return (content_type or "").split(";")[0].strip().lower()


def match_media(content, media):
    keys = {media_of(k): k for k in content}
    for candidate in (media, media.split("/")[0] + "/*", "*/*"):
        if candidate in keys:
            return keys[candidate]
    return None


def is_json_media(media):
    return media == "application/json" or media.endswith("+json")


def coerce_header(value, schema):
    kind = schema.get("type")
    kinds = kind if isinstance(kind, list) else [kind]
    if "integer" in kinds and re.fullmatch(r"-?\d+", value):
        return int(value)
    if "number" in kinds:
        try:
            return float(value)
        except ValueError:
            pass
    if "boolean" in kinds and value in ("true", "false"):
        return value == "true"
    return value


def check_exchange(doc, x, consistency=True):
    """The failures of one exchange against `doc`; `consistency` adds the checks that compare
    the server's documents with the files (left out when the document is a tampered copy)."""
    if x.error:
        return [x.error]
    op = doc.operations.get(x.op)
    if op is None:
        return [f"the document has no operation {x.op}"]
    r = x.reply
    if x.proxied:
        return [] if 400 <= r.status < 500 else [f"expected a 4xx, got {r.status}"]
    out = []
    problem = r.json() if media_of(r.header("Content-Type")) == "application/problem+json" else None
    if not meets(x.expect, r.status):
        detail = f" ({shorten(problem.get('detail', ''), 140)})" if isinstance(problem, dict) \
            else ""
        out.append(f"expected {expectation_text(x.expect)}, got {r.status}{detail}")
    responses = op.spec.get("responses", {})
    key = declared_key(responses, r.status)
    if key is None:
        out.append(f"status {r.status} is not declared (declared: {', '.join(responses)})")
        return out
    response = doc.deref(responses[key])
    out += check_headers(doc, response, r)
    out += check_body(doc, response, r)
    for check, doc_dependent in x.extras:
        if consistency or not doc_dependent:
            out += check(r, doc)
    return out


def check_headers(doc, response, r):
    out = []
    for name, header in response.get("headers", {}).items():
        if name.lower() == "content-type":
            continue
        header = doc.deref(header)
        value = r.header(name)
        if value is None:
            if header.get("required"):
                out.append(f"required header {name} is missing")
            continue
        schema = header.get("schema")
        if schema is not None:
            for e in doc.validate(schema, coerce_header(value, doc.deref(schema))):
                out.append(f"header {name}: {value!r}: {e.split(': ', 1)[-1]}")
    return out


def check_body(doc, response, r):
    if r.encoding_error:
        return [r.encoding_error]
    content = response.get("content")
    content_type = r.header("Content-Type")
    media = media_of(content_type)
    if not r.body:
        if content and r.status not in (204, 304):
            return [f"an empty body; the document declares {', '.join(content)}"]
        return []
    if r.status in (204, 304):
        return [f"a {r.status} with a body of {len(r.body)} bytes"]
    if not content:
        return [f"a body ({content_type or 'no Content-Type'}, {len(r.body)} bytes); "
                f"the document declares none"]
    if not content_type:
        return ["a body without Content-Type"]
    key = match_media(content, media)
    if key is None:
        return [f"Content-Type {content_type} is not declared ({', '.join(content)})"]
    schema = content[key].get("schema")
    if is_json_media(media):
        try:
            body = json.loads(r.body, parse_constant=not_json)
        except ValueError as e:
            return [f"the {media} body is not JSON: {shorten(e, 120)}"]
        out = []
        if media == "application/problem+json" and isinstance(body, dict) and \
                body.get("status") != r.status:
            out.append(f"the problem's status {body.get('status')} is not the HTTP status")
        if schema is not None:
            errors = doc.validate(schema, body)
            out += [f"body {e}" for e in errors[:3]]
            if len(errors) > 3:
                out.append(f"body: and {len(errors) - 3} more schema errors")
        return out
    try:
        text = r.body.decode("utf-8")
    except UnicodeDecodeError:
        if media.startswith("text/") or media.endswith("+xml"):
            return [f"the {media} body is not UTF-8"]
        return []
    if media.endswith("+xml"):
        try:
            xml.etree.ElementTree.fromstring(text)
        except xml.etree.ElementTree.ParseError as e:
            return [f"the {media} body is not well-formed XML: {e}"]
    return []


def not_json(constant):
    raise ValueError(f"{constant} is not JSON")


def names_parameter(name):
    """A 400 for a query parameter names it (errors[].path /name, or the detail)."""
    def check(r, doc):
        body = r.json()
        if r.status != 400 or not isinstance(body, dict):
            return []
        paths = [e.get("path") for e in body.get("errors", []) if isinstance(e, dict)]
        if f"/{name}" in paths or name in str(body.get("detail", "")):
            return []
        return [f"the problem does not name the parameter {name} "
                f"(errors {paths}, detail {shorten(body.get('detail', ''), 100)!r})"]
    return check


# --- the run -----------------------------------------------------------------------------------

class Run:
    def __init__(self, client, doc, args):
        self.client = client
        self.doc = doc
        self.args = args
        self.token = client.token
        self.exchanges = []
        self.created = {"createJob": [], "postSweep": []}
        self.deadline_s = args.timeout

    # One request to an operation of the document; records the exchange and returns the reply.
    def call(self, op_id, path=None, query=None, headers=(), body=None,
             content_type="application/json", expect=OK, note="", extras=(), auth=True,
             conditional=True):
        op = self.doc.operations.get(op_id)
        if op is None:
            self.exchanges.append(Exchange(op_id, "-", expect, error=f"no operation {op_id} "
                                           "in the document: the test cannot reach it"))
            return None
        target = self.target(op, path or {}, query)
        hdrs = list(headers)
        # The token with every request (a server with --token-reads on wants it on reads too;
        # one without ignores it there); auth=False and auth="..." test its absence or a bad one.
        if auth is True and self.token:
            hdrs.append(("Authorization", f"Bearer {self.token}"))
        elif isinstance(auth, str):
            hdrs.append(("Authorization", auth))
        data = None
        if body is not None:
            data = body if isinstance(body, bytes) else json.dumps(body).encode()
            if content_type is not None:
                hdrs.append(("Content-Type", content_type))
        label = f"{op.method} {shorten(target, 140)}" + (f" [{note}]" if note else "")
        x = Exchange(op_id, label, expect, extras=[(e, False) if callable(e) else e
                                                   for e in extras])
        r = self.record(x, lambda: self.client.send(op.method, target, hdrs, data))
        if r and conditional and op.method == "GET" and 200 <= r.status < 300 and r.header("ETag"):
            self.call(op_id, path, query, list(headers) + [("If-None-Match", r.header("ETag"))],
                      expect=frozenset({304}), note=(note + "; " if note else "") + "If-None-Match",
                      conditional=False)
        return r

    def raw(self, op_id, header_lines, payload=b"", expect=BAD, note=""):
        op = self.doc.operations[op_id]
        target = self.target(op, {}, None)
        lines = list(header_lines)
        if self.token:
            lines.append(f"Authorization: Bearer {self.token}")
        x = Exchange(op_id, f"{op.method} {target} [{note}]", expect, proxied=self.args.proxy)
        return self.record(x, lambda: self.client.send_raw(op.method, target, lines, payload))

    def record(self, x, send):
        """Sends, keeps the exchange and the ids of what it created; the reply or None."""
        try:
            x.reply = send()
        except (OSError, http.client.HTTPException) as e:
            x.error = f"no answer: {e}"
        self.exchanges.append(x)
        self.track(x.op, x.reply)
        return x.reply

    @staticmethod
    def target(op, path_values, query):
        path = op.path
        for name, value in path_values.items():
            path = path.replace("{" + name + "}", urllib.parse.quote(str(value), safe=""))
        if query:
            path += "?" + (query if isinstance(query, str) else urllib.parse.urlencode(query))
        return path

    def track(self, op_id, reply):
        if op_id in self.created and reply and reply.status in (200, 202):
            body = reply.json()
            if isinstance(body, dict) and isinstance(body.get("id"), str):
                if body["id"] not in self.created[op_id]:
                    self.created[op_id].append(body["id"])

    def fail(self, op_id, label, reason):
        x = Exchange(op_id, label, OK, error=reason)
        self.exchanges.append(x)

    # Polls GET op until `done(body)` or the deadline; the last answer's body, or None.
    def wait(self, op_id, ident, done, what):
        deadline = time.monotonic() + self.deadline_s
        pause = 0.02
        while True:
            r = self.call(op_id, {"id": ident}, note="poll", conditional=False)
            body = r.json() if r and r.status == 200 else None
            if body is not None and done(body):
                return body
            if r is None or r.status != 200 or time.monotonic() > deadline:
                self.fail(op_id, f"GET {ident}", f"setup: {what} not reached within "
                          f"{self.deadline_s:.0f} s (last status {body and body.get('status')})")
                return body
            time.sleep(pause)
            pause = min(pause * 1.5, 0.25)

    # --- document-driven requests --------------------------------------------------------------

    def query_cases(self, op_id, path, query=None, values=None, bad=None, only=None, skip=(),
                    unknown=True, headers=()):
        """Every query parameter of the operation (or `only` these): each valid value alone
        on top of `query` (2xx), each invalid one (400 naming it), a required one left out
        (400), and an unknown parameter (400)."""
        op = self.doc.operations.get(op_id)
        if op is None:
            return self.call(op_id)
        base = dict(query or {})
        values, bad = values or {}, bad or {}
        for p in op.query_params():
            name = p["name"]
            if name in skip or (only is not None and name not in only):
                continue
            schema = self.doc.deref(p.get("schema", {}))
            for v in list(values.get(name, [])) + valid_values(schema):
                self.call(op_id, path, {**base, name: v}, headers=headers)
            for v in list(bad.get(name, [])) + invalid_values(schema):
                self.call(op_id, path, {**base, name: v}, headers=headers, expect=frozenset({400}),
                          extras=[names_parameter(name)])
            if p.get("required") and name in base:
                rest = {k: v for k, v in base.items() if k != name}
                self.call(op_id, path, rest, headers=headers, expect=frozenset({400}),
                          note=f"without {name}", extras=[names_parameter(name)])
        if unknown:
            self.call(op_id, path, {**base, UNKNOWN_PARAMETER: "1"}, headers=headers,
                      expect=frozenset({400}), note="unknown query parameter",
                      extras=[names_parameter(UNKNOWN_PARAMETER)])

    def path_cases(self, op_id, path, query=None, only=None):
        """Each path parameter replaced by values that name nothing: 4xx."""
        op = self.doc.operations.get(op_id)
        if op is None:
            return self.call(op_id)
        for p in op.params:
            if p["in"] != "path" or (only is not None and p["name"] not in only):
                continue
            schema = self.doc.deref(p.get("schema", {}))
            for v in bad_path_values(p["name"], schema):
                self.call(op_id, {**path, p["name"]: v}, query, expect=BAD,
                          note=f"bad {p['name']}")

    def body_cases(self, op_id, valid, shape_errors, semantic_errors, path=None):
        """A body-taking operation: malformed JSON, wrong shapes (400), impossible values (422),
        wrong or missing Content-Type and a Content-Encoding (415), a chunked body or no
        Content-Length (411), too large (413), and, with a token, none or a wrong one (401)."""
        op = self.doc.operations[op_id]
        self.call(op_id, path, body=b'{"name": ', expect=frozenset({400}), note="malformed JSON")
        self.call(op_id, path, body=b"[]", expect=frozenset({400}), note="not an object")
        self.call(op_id, path, body={**valid, UNKNOWN_PARAMETER: 1}, expect=frozenset({400}),
                  note="unknown field")
        for b in shape_errors:
            self.call(op_id, path, body=b, expect=frozenset({400}), note="wrong shape")
        for b in semantic_errors:
            self.call(op_id, path, body=b, expect=frozenset({422}), note="impossible value")
        invalid = json.dumps({**valid, UNKNOWN_PARAMETER: 1}).encode()
        self.call(op_id, path, body=invalid, content_type="text/plain", expect=frozenset({415}),
                  note="text/plain")
        self.call(op_id, path, body=invalid, content_type=None, expect=frozenset({415}),
                  note="no Content-Type")
        self.call(op_id, path, body=gzip.compress(invalid),
                  headers=[("Content-Encoding", "gzip")], expect=frozenset({415}),
                  note="Content-Encoding gzip")
        # Behind a proxy (--proxy) these are the proxy's to answer: nginx reads a chunked body
        # and forwards it with a length (here malformed JSON: 400), refuses a large one itself.
        self.raw(op_id, ["Content-Type: application/json", "Transfer-Encoding: chunked"],
                 b"9\r\n{\"name\": \r\n0\r\n\r\n", expect=frozenset({411}),
                 note="chunked, no Content-Length")
        self.raw(op_id, ["Content-Type: application/json"], expect=frozenset({411}),
                 note="no Content-Length")
        self.raw(op_id, ["Content-Type: application/json", f"Content-Length: {ABOVE_ANY_MAX_BODY}"],
                 expect=frozenset({413}), note="Content-Length above any --max-body")
        if self.args.max_body:
            self.raw(op_id, ["Content-Type: application/json",
                             f"Content-Length: {self.args.max_body + 1}"],
                     expect=frozenset({413}), note="Content-Length --max-body + 1")
        self.raw(op_id, ["Content-Type: application/json", "Content-Length: 12x"],
                 expect=BAD, note="Content-Length not a number")
        if op.secured() and self.token:
            self.call(op_id, path, body=valid, auth=False, expect=frozenset({401}),
                      note="no token", extras=[www_authenticate])
            self.call(op_id, path, body=valid, auth="Bearer not-" + self.token,
                      expect=frozenset({401}), note="wrong token", extras=[www_authenticate])

    def transport_cases(self, op_id):
        """An operation without a body still refuses bad transport from the headers alone:
        chunked (411), a Content-Encoding (415), a Content-Length above any --max-body (413).
        Behind a proxy only the status class is checked, and not the chunked request: nginx
        reads it and forwards its empty body with a length, which is then a valid request."""
        if not self.args.proxy:
            self.raw(op_id, ["Transfer-Encoding: chunked"], b"0\r\n\r\n",
                     expect=frozenset({411}), note="chunked")
        self.raw(op_id, ["Content-Encoding: gzip", "Content-Length: 0"], expect=frozenset({415}),
                 note="Content-Encoding gzip")
        self.raw(op_id, [f"Content-Length: {ABOVE_ANY_MAX_BODY}"], expect=frozenset({413}),
                 note="Content-Length above any --max-body")

    def header_cases(self, op_id, body, path=None):
        """Header parameters with a length range: one shorter and one longer (400)."""
        op = self.doc.operations[op_id]
        for p in op.params:
            if p["in"] != "header":
                continue
            schema = self.doc.deref(p.get("schema", {}))
            lengths = []
            if "minLength" in schema:
                lengths.append(schema["minLength"] - 1)
            if "maxLength" in schema:
                lengths.append(schema["maxLength"] + 1)
            for n in lengths:
                if n < 0:
                    continue
                self.call(op_id, path, headers=[(p["name"], "k" * n)], body=body,
                          expect=frozenset({400}), note=f"{p['name']} of {n} characters")


def www_authenticate(r, doc):
    if r.status == 401 and not (r.header("WWW-Authenticate") or "").lower().startswith("bearer"):
        return ["a 401 without WWW-Authenticate: Bearer"]
    return []


def valid_values(schema):
    if "enum" in schema:
        return [str(v) for v in schema["enum"] if v is not None]
    if schema.get("type") == "integer":
        return [str(schema[k]) for k in ("minimum", "maximum") if k in schema]
    return []


def invalid_values(schema):
    if "enum" in schema:
        return ["contract-bogus"]
    kind = schema.get("type")
    if kind == "integer":
        out = ["x", "1.5"]
        if "minimum" in schema:
            out.append(str(schema["minimum"] - 1))
        if "maximum" in schema:
            out.append(str(schema["maximum"] + 1))
        return out
    if kind == "number":
        return ["x", "nan"]
    return []


def bad_path_values(name, schema):
    if "enum" in schema:
        return ["contract-bogus"]
    if schema.get("type") == "integer":
        return ["x", "-1", "1000000"]
    if name == "id":
        return ["not-an-id", "0" * 32]
    return ["contract-bogus"]


# --- what the test sends -----------------------------------------------------------------------

QUICK_BASE = {"trajectory": {"period": 2}, "simulation": {"duration": 0.5, "record_every": 10}}
# 2e6 control periods of 100 RK4 steps: a minute in a Release build, canceled long before.
SLOW_BASE = {"simulation": {"duration": 2000, "substeps": 100, "record_every": 1000}}


def grid_sweep(base, name):
    return {"name": name, "mode": "grid", "base": base, "vary": {"/controller/tau0": [20, 50]}}


STUDY = {"name": "contract study", "mode": "optimize", "base": QUICK_BASE,
         "vary": {"/controller/tau0": {"from": 20, "to": 200, "scale": "log"}},
         "objectives": [{"metric": "torque_variation"}],
         "algorithm": {"name": "pso", "population": 2, "seed": 1}, "budget": 4,
         "robust": {"samples": 2, "seed": 1, "draw": {"/plant/payload": {"uniform": [0, 1]}}}}


def finished(body):
    return body.get("status") in ("succeeded", "failed", "canceled")


def same_id(ident):
    def check(r, doc):
        body = r.json()
        if isinstance(body, dict) and body.get("id") != ident:
            return [f"the replay answers {body.get('id')}, not {ident}"]
        return []
    return check


def event_data(schema):
    """The event stream of a finished job or sweep: `state` then `end`, each the resource as
    components/schemas/`schema` describes it."""
    def check(r, doc):
        if r.status != 200:
            return []
        events = []
        for block in r.body.decode("utf-8", "replace").split("\n\n"):
            lines = block.split("\n")
            name = next((ln[7:] for ln in lines if ln.startswith("event: ")), None)
            data = "".join(ln[6:] for ln in lines if ln.startswith("data: "))
            if name:
                events.append((name, data))
        if [name for name, _ in events] != ["state", "end"]:
            return [f"the events of a finished {schema.lower()} are {[n for n, _ in events]}, "
                    "not state then end"]
        out = []
        for name, data in events:
            try:
                body = json.loads(data)
            except ValueError as e:
                out.append(f"event {name}: data is not JSON: {shorten(e, 100)}")
                continue
            out += [f"event {name}: {e}" for e in
                    doc.validate({"$ref": f"#/components/schemas/{schema}"}, body)[:3]]
        return out
    return check


def served_document(r, doc):
    if r.status != 200:
        return []
    served = r.json()
    # The served copy's $refs name the routes that serve the schema files (/v1/schemas/...).
    text = json.dumps(served)
    text = re.sub(r'"\$ref": "/v1/schemas/([a-z_]+)(\.schema\.json)?', r'"$ref": "\1.schema.json',
                  text)
    if json.loads(text) != doc.doc:
        return [f"the served document is not {doc.path.name} "
                f"(first difference at {first_difference(json.loads(text), doc.doc)})"]
    return []


def served_schema(name):
    def check(r, doc):
        if r.status != 200:
            return []
        body = r.json()
        out = []
        try:
            jsonschema.Draft202012Validator.check_schema(body)
        except jsonschema.SchemaError as e:
            out.append(f"not a valid 2020-12 schema: {shorten(e.message, 120)}")
        file = name if name.endswith(".schema.json") else name + ".schema.json"
        if file in doc.schema_files and body != doc.schema_files[file]:
            out.append(f"the served schema is not schemas/{file}")
        return out
    return check


def first_difference(a, b, where=""):
    if type(a) is not type(b):
        return where or "/"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{where}/{k}"
            if a[k] != b[k]:
                return first_difference(a[k], b[k], f"{where}/{k}")
    if isinstance(a, list):
        if len(a) != len(b):
            return where or "/"
        for i, (x, y) in enumerate(zip(a, b)):
            if x != y:
                return first_difference(x, y, f"{where}/{i}")
    return where or "/"


def exercise(run, local):
    """Every operation, valid and invalid; `local` is the LocalServer when the test started it."""
    key = "contract-" + secrets.token_hex(8)
    quick = {"name": "contract quick", **QUICK_BASE}

    # --- jobs, sweeps and a study to look at ---------------------------------------------------
    r = run.call("createJob", body=quick, headers=[("Idempotency-Key", key)],
                 expect=frozenset({202}))
    job = (r.json() or {}).get("id") if r else None
    if not job:
        run.fail("createJob", "POST /v1/jobs", "setup: no job was created; nothing else to test")
        return
    run.call("createJob", body=quick, headers=[("Idempotency-Key", key)],
             expect=frozenset({200}), note="same Idempotency-Key and body", extras=[same_id(job)])
    run.call("createJob", body={**quick, "name": "another"}, headers=[("Idempotency-Key", key)],
             expect=frozenset({422}), note="same Idempotency-Key, another body")
    r = run.call("postSweep", body=grid_sweep(QUICK_BASE, "contract grid"),
                 headers=[("Idempotency-Key", key)], expect=frozenset({202}))
    grid = (r.json() or {}).get("id") if r else None
    run.call("postSweep", body=grid_sweep(QUICK_BASE, "contract grid"),
             headers=[("Idempotency-Key", key)], expect=frozenset({200}),
             note="same Idempotency-Key and body", extras=[same_id(grid)])
    run.call("postSweep", body=grid_sweep(QUICK_BASE, "another"),
             headers=[("Idempotency-Key", key)], expect=frozenset({422}),
             note="same Idempotency-Key, another body")
    r = run.call("postSweep", body=STUDY, expect=frozenset({202}))
    study = (r.json() or {}).get("id") if r else None
    if local:
        # --max-queued-simulations 50 (LocalServer): 60 points are refused before any runs.
        run.call("postSweep", body={"mode": "grid", "base": QUICK_BASE, "vary": {
            "/controller/tau0": {"from": 20, "to": 80, "steps": 60}}},
            expect=frozenset({503}), note="above --max-queued-simulations")

    # Bad bodies, headers and tokens on the body-taking operations.
    run.body_cases("createJob", quick, [{"simulation": {"duration": "long"}}],
                   [{"robot": {"m1": -1}}])
    run.header_cases("createJob", {"name": "contract header probe", **QUICK_BASE})
    run.body_cases("postSweep", grid_sweep(QUICK_BASE, "contract"), [{"mode": "sideways"}],
                   [{"mode": "grid", "vary": {"/controller/nope": [1]}},
                    {"mode": "grid", "vary": {"/controller/tau0": [50, -1]}}])
    run.header_cases("postSweep", grid_sweep(QUICK_BASE, "contract header probe"))
    run.call("computeBounds", body={})
    run.call("computeBounds", body={"robot": {"m2": 2}, "xi": 5})
    run.call("computeBounds", body={"actuator": {"time_constant": [0.005, 0.005]}},
             note="with an actuator: assumes")
    # A job on a real arm (an actuator and a sensor section): 23 trace channels, a prediction.
    real = {"name": "contract real arm", **QUICK_BASE,
            "controller": {"type": "componentwise"},
            "actuator": {"time_constant": [0.005, 0.005], "delay_periods": 1},
            "sensor": {"resolution": [1e-4, 1e-4], "velocity": "difference",
                       "velocity_cutoff": 100, "noise": {"q": [1e-5, 1e-5], "seed": 3}}}
    r = run.call("createJob", body=real, expect=frozenset({202}), note="actuator and sensor")
    real_job = (r.json() or {}).get("id") if r else None
    run.body_cases("createJob", real, [{"sensor": {"velocity": "fast"}},
                                       {"actuator": {"delay_periods": 1.5}},
                                       {"sensor": {"noise": {"seed": -1}}}],
                   [{"sensor": {"velocity_cutoff": 500}}, {"actuator": {"rate_limit": [1, 1]}},
                    {"sensor": {"noise": {"q": [1e-4, 0]}}}])
    run.body_cases("computeBounds", {}, [{"robot": {"m1": "heavy"}}], [{"robot": {"m1": -1}}])
    run.query_cases("computeBounds", None, unknown=False)
    run.call("computeBounds", query={UNKNOWN_PARAMETER: "1"}, body={}, expect=frozenset({400}),
             note="unknown query parameter", extras=[names_parameter(UNKNOWN_PARAMETER)])
    # Valid bodies, so that only the parameter is wrong (what a server that ignores it
    # creates is deleted at the end).
    for op_id, body in (("createJob", quick), ("postSweep", grid_sweep(QUICK_BASE, "contract"))):
        run.call(op_id, query={UNKNOWN_PARAMETER: "1"}, body=body, expect=frozenset({400}),
                 note="unknown query parameter", extras=[names_parameter(UNKNOWN_PARAMETER)])

    # Transport refused on reads as on writes (411, 413 and 415 are declared on every operation).
    for op_id in ("listJobs", "listSweeps", "healthz"):
        run.transport_cases(op_id)

    # Reads that need nothing finished.
    for op_id in ("getOpenApi", "getMetrics", "getVersion", "livez", "readyz", "healthz"):
        extras = [(served_document, True)] if op_id == "getOpenApi" else []
        run.call(op_id, extras=extras)
        run.call(op_id, headers=[("Accept-Encoding", "gzip")], note="gzip", extras=extras)
        run.query_cases(op_id, None)
    op = run.doc.operations.get("getSchema")
    names = list(op.param("name", "path")["schema"].get("enum", [])) if op else []
    for file in run.doc.schema_files:
        stem = file.removesuffix(".schema.json")
        for n in (stem, file):
            if n not in names:
                names.append(n)
    for n in names:
        run.call("getSchema", {"name": n}, extras=[(served_schema(n), True)])
    run.path_cases("getSchema", {})
    run.query_cases("getSchema", {"name": "job"})

    run.wait("getJob", job, finished, "the quick job finished")
    if real_job:
        run.wait("getJob", real_job, finished, "the real-arm job finished")
        run.call("getJob", {"id": real_job}, note="actuator and sensor")
        run.call("getTrace", {"id": real_job}, note="23 channels")
        run.call("getTrace", {"id": real_job}, {"channels": "t,tau1,tau_cmd1,q1_meas,dq2_meas"},
                 note="command and measurement channels")
    if grid:
        run.wait("getSweep", grid, finished, "the grid finished")
    if study:
        run.wait("getSweep", study, finished, "the study finished")

    # --- jobs ----------------------------------------------------------------------------------
    jpath = {"id": job}
    run.call("getJob", jpath, headers=[("Accept-Encoding", "gzip")], note="gzip")
    run.path_cases("getJob", jpath)
    run.query_cases("getJob", jpath)
    page = run.call("listJobs", None, {"limit": "1"})
    cursor = (page.json() or {}).get("next_cursor") if page else None
    run.query_cases("listJobs", None, values={"cursor": [cursor] if cursor else []},
                    bad={"cursor": ["abc", "0"]})
    run.call("listJobs", headers=[("Accept-Encoding", "gzip")], note="gzip")
    run.call("getTrace", jpath, headers=[("Accept-Encoding", "gzip")], note="gzip")
    run.call("getTrace", jpath, headers=[("Accept", "text/csv")], note="Accept: text/csv")
    run.query_cases("getTrace", jpath, values={"channels": ["t,q1,tau1"], "t0": ["0.1"],
                                               "t1": ["0.3"]}, bad={"channels": ["t,bogus"]})
    run.call("getTrace", jpath, {"t0": "0.4", "t1": "0.1"}, expect=frozenset({400}),
             note="t0 after t1")
    run.path_cases("getTrace", jpath)
    plot_kinds = enum_of(run, "getPlot", "kind") or ["errors"]
    for kind in plot_kinds:
        run.call("getPlot", {"id": job, "kind": kind})
    # errors: a plot with a log form, so that every parameter applies.
    run.query_cases("getPlot", {"id": job, "kind": "errors"})
    run.path_cases("getPlot", {"id": job, "kind": "errors"})
    # Inapplicable: the workspace plot has no log form (only errors and sliding have).
    run.call("getPlot", {"id": job, "kind": "workspace"}, {"scale": "log"},
             expect=frozenset({400}), note="inapplicable", extras=[names_parameter("scale")])
    run.call("getAnimation", jpath)
    run.query_cases("getAnimation", jpath, values={"speed": ["0.5", "100"]},
                    bad={"speed": ["0", "-1", "101", "inf"]})
    run.path_cases("getAnimation", jpath)
    run.call("getJobEvents", jpath, extras=[(event_data("Job"), True)])
    run.path_cases("getJobEvents", jpath)
    run.query_cases("getJobEvents", jpath)
    run.call("getReport", jpath)
    run.query_cases("getReport", jpath)
    run.path_cases("getReport", jpath)
    run.query_cases("comparePlot", None, {"jobs": job}, skip=("joint",),
                    bad={"jobs": ["", ",".join([job] * 9)]})
    # ?joint= picks a torque panel: it applies to kind=torques only.
    run.query_cases("comparePlot", None, {"jobs": job, "kind": "torques"}, only=("joint",),
                    unknown=False)
    run.call("comparePlot", query={"jobs": job, "kind": "workspace", "joint": "1"},
             expect=frozenset({400}), note="inapplicable", extras=[names_parameter("joint")])
    run.call("comparePlot", query={"jobs": "0" * 32}, expect=frozenset({404}), note="unknown job")

    # --- sweeps and the study ------------------------------------------------------------------
    if grid:
        gpath = {"id": grid}
        run.call("getSweep", gpath, headers=[("Accept-Encoding", "gzip")], note="gzip")
        run.query_cases("getSweep", gpath, values={"best": ["rms_ee_error"]},
                        bad={"best": ["bogus"]})
        run.path_cases("getSweep", gpath)
        run.call("getSweepEvents", gpath, extras=[(event_data("Sweep"), True)])
        run.path_cases("getSweepEvents", gpath)
        run.query_cases("getSweepEvents", gpath)
        run.call("getSweepPoints", gpath, headers=[("Accept", "text/csv")], note="Accept: text/csv")
        run.query_cases("getSweepPoints", gpath)
        run.path_cases("getSweepPoints", gpath)
        ppath = {"id": grid, "n": 1}
        run.call("getSweepPointTrace", ppath, headers=[("Accept-Encoding", "gzip")], note="gzip")
        run.query_cases("getSweepPointTrace", ppath, values={"channels": ["t,q1"], "t0": ["0.1"],
                                                             "t1": ["0.3"]},
                        bad={"channels": ["bogus"]})
        run.path_cases("getSweepPointTrace", ppath)
        for kind in enum_of(run, "getSweepPointPlot", "kind") or ["errors"]:
            run.call("getSweepPointPlot", {**ppath, "kind": kind})
        run.query_cases("getSweepPointPlot", {**ppath, "kind": "errors"})
        run.path_cases("getSweepPointPlot", {**ppath, "kind": "errors"})
        run.call("getSweepPointPlot", {**ppath, "kind": "workspace"}, {"scale": "log"},
                 expect=frozenset({400}), note="inapplicable", extras=[names_parameter("scale")])
        run.call("getSweepPointAnimation", ppath)
        run.query_cases("getSweepPointAnimation", ppath, values={"speed": ["2"]},
                        bad={"speed": ["0"]})
        run.path_cases("getSweepPointAnimation", ppath)
        run.call("getSweepPointSamples", ppath, expect=frozenset({404}), note="not robust")
        mpath = {"id": grid, "metric": "rms_ee_error"}
        run.call("getSweepPlot", mpath)
        run.query_cases("getSweepPlot", mpath, skip={"x", "y", "color"})
        run.path_cases("getSweepPlot", mpath)
        # Inapplicable: x is the pareto plot's (of a study).
        run.call("getSweepPlot", mpath, {"x": "rms_ee_error"}, expect=frozenset({400}),
                 note="inapplicable", extras=[names_parameter("x")])
    # A grid of three parameters has no plot (409), whatever its state.
    r = run.call("postSweep", body={"name": "contract 3-d", "mode": "grid", "base": QUICK_BASE,
                                    "vary": {"/controller/tau0": [50], "/controller/c/0": [10],
                                             "/controller/boundary_layer": [0]}},
                 expect=frozenset({202}))
    cube = (r.json() or {}).get("id") if r else None
    if cube:
        run.call("getSweepPlot", {"id": cube, "metric": "rms_ee_error"}, expect=frozenset({409}),
                 note="three parameters")
    if study:
        spath = {"id": study}
        run.call("getSweep", spath)
        for metric in ("convergence", "pareto", "designs", "rms_ee_error"):
            run.call("getSweepPlot", {"id": study, "metric": metric})
        run.query_cases("getSweepPlot", {"id": study, "metric": "pareto"},
                        only={"x", "y", "color"}, unknown=False,
                        values={"x": ["rms_ee_error"], "y": ["max_abs_tau"],
                                "color": ["/controller/tau0", "rms_ee_error"]},
                        bad={"x": ["bogus"], "y": ["bogus"], "color": ["/nope"]})
        run.call("getSweepPoints", spath)
        run.call("getSweepPointSamples", {"id": study, "n": 0})
        run.query_cases("getSweepPointSamples", {"id": study, "n": 0})
        run.path_cases("getSweepPointSamples", {"id": study, "n": 0})
        run.call("getSweepPointTrace", {"id": study, "n": 0}, {"channels": "t,tau1"})
    run.call("listSweeps")
    page = run.call("listSweeps", query={"limit": "1"})
    cursor = (page.json() or {}).get("next_cursor") if page else None
    run.query_cases("listSweeps", None, values={"cursor": [cursor] if cursor else []},
                    bad={"cursor": ["abc", "0"]})

    # --- what is not finished: a long job and a long sweep, canceled -----------------------------
    r = run.call("createJob", body={"name": "contract slow", **SLOW_BASE}, expect=frozenset({202}))
    slow = (r.json() or {}).get("id") if r else None
    r = run.call("postSweep", body=grid_sweep(SLOW_BASE, "contract slow"), expect=frozenset({202}))
    slow_grid = (r.json() or {}).get("id") if r else None
    if slow:
        run.wait("getJob", slow, lambda b: b.get("status") != "queued", "the slow job running")
    if slow_grid:
        run.wait("getSweep", slow_grid, lambda b: b.get("status") != "queued",
                 "the slow grid running")
    # With both workers busy these wait in the queue: canceled at once (200).
    r = run.call("createJob", body={"name": "contract queued", **SLOW_BASE},
                 expect=frozenset({202}))
    queued = (r.json() or {}).get("id") if r else None
    if queued:
        run.call("deleteJob", {"id": queued}, expect=frozenset({200, 202}), note="cancel queued")
    r = run.call("postSweep", body=grid_sweep(SLOW_BASE, "contract queued"),
                 expect=frozenset({202}))
    queued = (r.json() or {}).get("id") if r else None
    if queued:
        run.call("deleteSweep", {"id": queued}, expect=frozenset({200, 202}),
                 note="cancel queued")
    if local and slow and slow_grid:
        waiting_is_bounded(run, local, slow, slow_grid)
    if slow:
        spath = {"id": slow}
        not_yet = frozenset({409})
        run.call("getTrace", spath, expect=not_yet, note="not finished")
        run.call("getPlot", {**spath, "kind": "errors"}, expect=not_yet, note="not finished")
        run.call("getAnimation", spath, expect=not_yet, note="not finished")
        run.call("getReport", spath, expect=not_yet, note="not finished")
        run.call("comparePlot", query={"jobs": f"{job},{slow}"}, expect=not_yet,
                 note="not finished")
        run.call("deleteJob", spath, expect=frozenset({200, 202}), note="cancel")
    if slow_grid:
        sgpath = {"id": slow_grid}
        run.call("getSweep", sgpath, note="active")
        run.call("getSweepPlot", {**sgpath, "metric": "rms_ee_error"}, note="active")
        run.call("getSweepPointTrace", {**sgpath, "n": 1}, expect=frozenset({409}),
                 note="not finished")
        run.call("getSweepPointPlot", {**sgpath, "n": 1, "kind": "errors"},
                 expect=frozenset({409}), note="not finished")
        run.call("getSweepPointAnimation", {**sgpath, "n": 1}, expect=frozenset({409}),
                 note="not finished")
        run.call("deleteSweep", sgpath, expect=frozenset({200, 202}), note="cancel")
    if slow:
        run.wait("getJob", slow, finished, "the slow job canceled")
        run.call("getTrace", {"id": slow}, expect=frozenset({200, 409}), note="canceled")
    if slow_grid:
        run.wait("getSweep", slow_grid, finished, "the slow grid canceled")


def waiting_is_bounded(run, local, job, sweep):
    """The server started here takes one waiter and one event stream (LocalServer): with one
    of each held open on the running job, the next ones on the job and on the sweep get 503."""
    held = []
    try:
        for target in (f"/v1/jobs/{job}?wait=60", f"/v1/jobs/{job}/events"):
            held.append(run.client.open_pending(target))
        deadline = time.monotonic() + run.deadline_s
        while run.client.gauge("smcsim_waiting_requests") != 1 or \
                run.client.gauge("smcsim_event_streams") != 1:
            if time.monotonic() > deadline:
                run.fail("getJob", "GET ?wait=60", "setup: the held waiter and stream were not "
                         "counted in /metrics")
                return
            time.sleep(0.02)
        busy = frozenset({503})
        run.call("getJob", {"id": job}, {"wait": "60"}, expect=busy, note="--max-waiters 1 held")
        run.call("getSweep", {"id": sweep}, {"wait": "60"}, expect=busy,
                 note="--max-waiters 1 held")
        run.call("getJobEvents", {"id": job}, expect=busy, note="--max-event-streams 1 held")
        run.call("getSweepEvents", {"id": sweep}, expect=busy, note="--max-event-streams 1 held")
    finally:
        for sock in held:
            sock.close()


def enum_of(run, op_id, name):
    op = run.doc.operations.get(op_id)
    p = op.param(name, "path") if op else None
    return list(run.doc.deref(p.get("schema", {})).get("enum", [])) if p else []


def clean_up(run):
    """DELETE what the run created (204), then again (404). The first of each kind is asked
    with an unknown query parameter first (400, and nothing deleted)."""
    for op_id, get_op, delete_op in (("createJob", "getJob", "deleteJob"),
                                     ("postSweep", "getSweep", "deleteSweep")):
        for i, ident in enumerate(run.created[op_id]):
            path = {"id": ident}
            r = None
            if i == 0:
                r = run.call(delete_op, path, {UNKNOWN_PARAMETER: "1"}, expect=frozenset({400}),
                             note="unknown query parameter",
                             extras=[names_parameter(UNKNOWN_PARAMETER)])
            if r is None or r.status not in (200, 202, 204):
                r = run.call(delete_op, path, expect=frozenset({200, 202, 204}))
            if r and r.status in (200, 202):
                run.wait(get_op, ident, finished, f"{ident} canceled")
                r = run.call(delete_op, path, expect=frozenset({204}))
            if r and r.status == 204:
                run.call(get_op, path, expect=frozenset({404}), note="deleted")
                run.call(delete_op, path, expect=frozenset({404}), note="deleted")
    for delete_op in ("deleteJob", "deleteSweep"):
        run.call(delete_op, {"id": "0" * 32}, expect=frozenset({404}), note="unknown id")
        run.call(delete_op, {"id": "not-an-id"}, expect=BAD, note="bad id")
        run.query_cases(delete_op, {"id": "0" * 32}, unknown=False)
        if run.token:
            run.call(delete_op, {"id": "0" * 32}, auth=False, expect=frozenset({401}),
                     note="no token", extras=[www_authenticate])
            run.call(delete_op, {"id": "0" * 32}, auth="Bearer not-" + run.token,
                     expect=frozenset({401}), note="wrong token", extras=[www_authenticate])


def drain(run, local):
    """SIGTERM with a job running: while the server drains, admission and readiness say 503."""
    r = run.call("createJob", body={"name": "contract drain", **SLOW_BASE}, expect=frozenset({202}))
    ident = (r.json() or {}).get("id") if r else None
    if not ident:
        return
    # Running in the runner, not only claimed in the store: a SIGTERM between the claim and the
    # worker's taking it on sends the job back to the queue at once, and the server exits
    # without a drain to check (CI, 55fb227). Progress comes from the worker.
    run.wait("getJob", ident, lambda b: b.get("status") == "running" and b.get("progress", 0) > 0,
             "the drain job running")
    local.proc.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        r = run.call("readyz", expect=frozenset({200, 503}), note="draining")
        if r is None or r.status == 503:
            break
        time.sleep(0.01)
    run.call("readyz", expect=frozenset({503}), note="draining")
    run.call("healthz", expect=frozenset({503}), note="draining")
    run.call("createJob", body=QUICK_BASE, expect=frozenset({503}), note="draining")
    run.call("postSweep", body=grid_sweep(QUICK_BASE, "late"), expect=frozenset({503}),
             note="draining")
    run.created["createJob"].remove(ident)


def coverage(doc, exchanges):
    """Every operation of the document had a valid request answered 2xx and an invalid one
    answered 4xx."""
    out = []
    for op_id in doc.operations:
        mine = [x for x in exchanges if x.op == op_id and x.reply]
        if not any(x.expect != BAD and 200 <= x.reply.status < 300 for x in mine):
            out.append((op_id, "-", "no valid request was answered 2xx"))
        if not any(x.expect != OK and 400 <= x.reply.status < 500 for x in mine):
            out.append((op_id, "-", "no invalid request was answered 4xx"))
    return out


def failures(doc, exchanges, consistency=True):
    out = []
    for x in exchanges:
        for reason in check_exchange(doc, x, consistency):
            out.append((x.op, x.label, reason))
    return out + coverage(doc, exchanges)


def unexercised(doc, exchanges):
    seen = {(x.op, str(x.reply.status)) for x in exchanges if x.reply}
    out = []
    for op_id, op in doc.operations.items():
        missing = [s for s in op.spec.get("responses", {}) if (op_id, s) not in seen]
        if missing:
            out.append(f"{op_id} {', '.join(missing)}")
    return out


# --- a server of our own -----------------------------------------------------------------------

def test_pg_db():
    """With SMCSIM_TEST_PG=<socketdir>:<port>: a new database there and its URL (the format of
    test_db() in tests/api/harness.cpp); otherwise None."""
    spec = os.environ.get("SMCSIM_TEST_PG")
    if not spec:
        return None
    host, sep, port = spec.rpartition(":")
    if not sep:
        raise SystemExit(f"contract_test: SMCSIM_TEST_PG must be <socketdir>:<port>, not {spec!r}")
    name = "t_contract_" + secrets.token_hex(8)
    psql = ["/usr/bin/psql", "-X", "-q", "-h", host, "-p", port, "-U", "postgres", "-d", "postgres",
            "-c", f"CREATE DATABASE {name}"]
    done = subprocess.run(psql, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"contract_test: cannot create the test database: {' '.join(psql)}: "
                         f"{done.stdout}{done.stderr}")
    return f"postgresql:///{name}?host={host}&port={port}&user=postgres"


class LocalServer:
    def __init__(self, binary, timeout, db=None, token_reads=False):
        self.dir = tempfile.TemporaryDirectory(prefix="smcsim-contract-")
        self.token = secrets.token_hex(16)
        self.log_path = pathlib.Path(self.dir.name) / "server.log"
        out_path = pathlib.Path(self.dir.name) / "stdout"
        db = db or test_pg_db() or str(pathlib.Path(self.dir.name) / "smcsim.db")
        args = [binary, "--host", "127.0.0.1", "--port", "0", "--db", db, "--workers", "2",
                "--token", self.token, "--max-queued-simulations", "50",
                "--max-waiters", "1", "--max-event-streams", "1"]
        if token_reads:
            args += ["--token-reads", "on"]
        with open(out_path, "wb") as out, open(self.log_path, "wb") as log:
            self.proc = subprocess.Popen(args, stdout=out, stderr=log)
        deadline = time.monotonic() + timeout
        self.url = None
        while self.url is None:
            m = re.search(r"listening on (http://[0-9.]+:\d+)", out_path.read_text())
            if m:
                self.url = m.group(1)
            elif self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise SystemExit(f"contract_test: {binary} did not start:\n{self.log_tail()}")
            else:
                time.sleep(0.02)

    def log_tail(self):
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-20:])
        except OSError:
            return ""

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            rc = self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        return rc

    def close(self):
        self.dir.cleanup()


# --- tampered documents ------------------------------------------------------------------------

def operation_of(doc, op_id):
    for item in doc["paths"].values():
        for op in item.values():
            if isinstance(op, dict) and op.get("operationId") == op_id:
                return op
    raise KeyError(op_id)


def tamperings():
    """(what, how(doc, schema_files), the operation whose answers must now fail; None: any)."""
    def drop(op_id, status):
        return lambda d, s: operation_of(d, op_id)["responses"].pop(status)

    def require(d, s):
        d["components"]["schemas"]["Job"]["required"].append("contract_never_sent")

    def retype(d, s):
        d["components"]["schemas"]["Job"]["properties"]["samples"]["type"] = "string"

    def retype_bounds(d, s):
        d["components"]["schemas"]["Bounds"]["properties"]["tau0_min"] = {"type": "string"}

    def require_problem(d, s):
        s["problem.schema.json"]["required"].append("contract_never_sent")

    def media(d, s):
        content = operation_of(d, "getPlot")["responses"]["200"]["content"]
        content["image/png"] = content.pop("image/svg+xml")

    def header(d, s):
        operation_of(d, "getTrace")["responses"]["200"].setdefault("headers", {})[
            "X-Contract-Never-Sent"] = {"required": True, "schema": {"type": "string"}}

    return [
        ("202 removed from createJob", drop("createJob", "202"), "createJob"),
        ("400 removed from listJobs", drop("listJobs", "400"), "listJobs"),
        ("304 removed from getTrace", drop("getTrace", "304"), "getTrace"),
        ("a required property added to the Job schema", require, "getJob"),
        ("Job.samples made a string", retype, "getJob"),
        ("Bounds.tau0_min made a string", retype_bounds, "computeBounds"),
        ("a required property added to problem.schema.json", require_problem, None),
        ("getPlot's image/svg+xml renamed image/png", media, "getPlot"),
        ("a required header added to getTrace's 200", header, "getTrace"),
    ]


def self_test(doc, exchanges):
    baseline = set(failures(doc, exchanges, consistency=False))
    print(f"self-test: the document as it is: {len(baseline)} failures "
          f"(run without --self-test to see them)")
    missed = 0
    for what, how, op_id in tamperings():
        with tempfile.TemporaryDirectory(prefix="smcsim-tampered-") as d:
            tampered = copy.deepcopy(doc.doc)
            files = copy.deepcopy(doc.schema_files)
            how(tampered, files)
            pathlib.Path(d, "openapi.json").write_text(json.dumps(tampered, indent=2))
            for name, schema in files.items():
                pathlib.Path(d, name).write_text(json.dumps(schema, indent=2))
            new = [f for f in failures(Document(pathlib.Path(d, "openapi.json")), exchanges,
                                       consistency=False)
                   if f not in baseline and (op_id is None or f[0] == op_id)]
        if new:
            print(f"self-test: caught: {what} ({len(new)} new failures, e.g. "
                  f"{new[0][0]} {new[0][1]}: {new[0][2]})")
        else:
            missed += 1
            print(f"FAIL self-test: NOT caught: {what}")
    print(f"self-test: {len(tamperings()) - missed}/{len(tamperings())} tamperings caught")
    return 1 if missed else 0


# --- main --------------------------------------------------------------------------------------

def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=__doc__.split("\n\n", 1)[1])
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--url", help="a running server, http://host:port")
    where.add_argument("--binary", help="an smcsim executable to start on a free port")
    parser.add_argument("--token", default=os.environ.get("SMCSIM_TOKEN") or None,
                        help="the server's --token (default $SMCSIM_TOKEN)")
    parser.add_argument("--db", help="with --binary: the server's --db, a path or a database "
                                     "URL (default: a temporary file, or see SMCSIM_TEST_PG)")
    parser.add_argument("--openapi", default=str(DEFAULT_DOCUMENT),
                        help="the document (default: schemas/openapi.json of this checkout)")
    parser.add_argument("--proxy", action="store_true",
                        help="behind a reverse proxy that answers chunked and oversized "
                             "bodies itself (nginx): those only need a 4xx")
    parser.add_argument("--max-body", type=int, default=None,
                        help="the server's --max-body, to test one byte above it")
    parser.add_argument("--timeout", type=float, default=240,
                        help="seconds to wait for a job or sweep (default 240)")
    parser.add_argument("--self-test", action="store_true",
                        help="check that tampered copies of the document are caught")
    parser.add_argument("--token-reads", action="store_true",
                        help="with --binary: start the server with --token-reads on (every "
                             "request but the health probes needs the token)")
    args = parser.parse_args()
    if args.db and not args.binary:
        parser.error("--db needs --binary (it is the --db of the server started here)")

    doc = Document(args.openapi)
    started = time.monotonic()
    local = None
    if args.binary:
        local = LocalServer(args.binary, 60, args.db, args.token_reads)
        args.token = local.token
        if args.max_body is None:
            args.max_body = DEFAULT_MAX_BODY
    run = Run(Client(args.url or local.url, args.token), doc, args)
    try:
        exercise(run, local)
    finally:
        try:
            clean_up(run)
            if local and not args.self_test:
                drain(run, local)
        finally:
            if local:
                rc = local.stop()
                if rc != 0:
                    run.fail("-", "the server", f"exited with status {rc}:\n{local.log_tail()}")
                local.close()
    elapsed = time.monotonic() - started
    if args.self_test:
        status = self_test(doc, run.exchanges)
        print(f"self-test: {len(run.exchanges)} requests, {elapsed:.1f} s")
        return status
    found = failures(doc, run.exchanges)
    for op_id, label, reason in found:
        print(f"FAIL {op_id} {label}: {reason}")
    for line in unexercised(doc, run.exchanges):
        print(f"note: declared but not seen: {line}")
    print(f"contract: {len(run.exchanges)} requests over {len(doc.operations)} operations of "
          f"{doc.path}, {len(found)} failures, {elapsed:.1f} s")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
