"""Unit tests of smcsim_client.py without a server: tables with and without pandas, the event
stream parser, errors and the 503 retry (a local http.server answering canned bodies).

    python3 examples/python/test_smcsim_client.py
"""
import http.server
import json
import pathlib
import sys
import threading
import types
import unittest
from unittest import mock

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import smcsim_client  # noqa: E402

CSV = "t_s,q1_rad,label\n0,0.5,a\n0.001,,b\n"


class Canned(http.server.BaseHTTPRequestHandler):
    """GET path -> (status, headers, body) from the class's `answers`, popped in order."""
    answers = {}
    seen = []

    def do_GET(self):  # noqa: N802 (http.server's name)
        Canned.seen.append(self.path)
        status, headers, body = Canned.answers[self.path.split("?")[0]].pop(0)
        self.send_response(status)
        for name, value in headers.items():
            self.send_header(name, value)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


class ClientTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Canned)
        threading.Thread(target=cls.server.serve_forever, daemon=True).start()
        cls.client = smcsim_client.Client(f"http://127.0.0.1:{cls.server.server_port}")

    @classmethod
    def tearDownClass(cls):
        cls.server.shutdown()
        cls.server.server_close()

    def setUp(self):
        Canned.answers.clear()
        Canned.seen.clear()

    def test_a_table_is_a_list_of_dicts_of_numbers_without_pandas(self):
        with mock.patch.dict(sys.modules, {"pandas": None}):  # import pandas fails
            rows = smcsim_client._table(CSV, None)
        self.assertEqual(rows, [{"t_s": 0.0, "q1_rad": 0.5, "label": "a"},
                                {"t_s": 0.001, "q1_rad": None, "label": "b"}])

    def test_a_table_is_a_data_frame_when_pandas_imports(self):
        fake = types.ModuleType("pandas")
        fake.DataFrame = lambda rows: ("frame", rows)
        with mock.patch.dict(sys.modules, {"pandas": fake}):
            kind, rows = smcsim_client._table(CSV, None)
            self.assertEqual(kind, "frame")
            self.assertEqual(rows[0]["q1_rad"], 0.5)
            self.assertIsInstance(smcsim_client._table(CSV, False), list)  # asked for a list

    def test_events_are_parsed_until_the_end_event(self):
        body = (b"retry: 2000\n\nevent: state\ndata: {\"status\": \"queued\"}\n\n"
                b": keep-alive\n\nevent: progress\ndata: {\"progress\": 0.5}\n\n"
                b"event: end\ndata: {\"status\": \"succeeded\"}\n\n")
        Canned.answers["/v1/jobs/j/events"] = [(200, {"Content-Type": "text/event-stream"}, body)]
        self.assertEqual(list(self.client.job_events("j")),
                         [("state", {"status": "queued"}), ("progress", {"progress": 0.5}),
                          ("end", {"status": "succeeded"})])

    def test_wait_asks_again_until_finished(self):
        Canned.answers["/v1/jobs/j"] = [
            (200, {"Retry-After": "1"}, json.dumps({"status": "running"}).encode()),
            (200, {}, json.dumps({"status": "succeeded"}).encode())]
        self.assertEqual(self.client.wait_job("j")["status"], "succeeded")
        self.assertEqual(Canned.seen, ["/v1/jobs/j?wait=60", "/v1/jobs/j?wait=60"])

    def test_a_problem_is_raised_and_a_busy_get_retried(self):
        problem = {"status": 404, "detail": "no job with id 'x'",
                   "errors": [{"path": "/id", "message": "unknown"}]}
        Canned.answers["/v1/jobs/x"] = [(404, {}, json.dumps(problem).encode())]
        with self.assertRaises(smcsim_client.ApiError) as caught:
            self.client.job("x")
        self.assertEqual(caught.exception.status, 404)
        self.assertIn("/id: unknown", str(caught.exception))
        Canned.answers["/v1/jobs/y"] = [
            (503, {"Retry-After": "0"}, json.dumps({"status": 503}).encode()),
            (200, {}, json.dumps({"status": "succeeded"}).encode())]
        self.assertEqual(self.client.job("y")["status"], "succeeded")


if __name__ == "__main__":
    unittest.main()
