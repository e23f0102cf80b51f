"""A stand-in for linkaged's job-run routes under the prefix /prefix, for
tests/cli/jobrun.sh: it serves the specs of three jobs and takes their progress and
results over HTTP/1.1 with keep-alive and chunked answers, each job a scenario. It writes
its port to PORTFILE and one JSON line per request to LOG.

usage: stub_api.py PORTFILE LOG ASSEMBLY
  job 1, flaky : the spec answers 503 twice, then 404 {"error": ...}
  job 2, cancel: the spec (chunked), then the first progress post is told to stop
  job 3, finish: the spec (chunked), every progress post 200, the result 200
"""
import http.server, json, os, re, sys

portfile, log, assembly = sys.argv[1:4]
SCENARIOS = {1: "flaky", 2: "cancel", 3: "finish"}
spec_calls = {}


class Handler(http.server.BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"

    def log_message(self, *args):
        pass

    def record(self, body):
        with open(log, "a") as f:
            f.write(json.dumps({"method": self.command, "path": self.path,
                                "auth": self.headers.get("Authorization"),
                                "agent": self.headers.get("User-Agent"),
                                "type": self.headers.get("Content-Type"),
                                "body": body}) + "\n")

    def answer(self, status, doc, chunked=False):
        data = json.dumps(doc).encode()
        self.send_response(status)
        self.send_header("Content-Type", "application/json")
        if chunked:
            self.send_header("Transfer-Encoding", "chunked")
            self.end_headers()
            for i in range(0, len(data), 1000):
                part = data[i:i + 1000]
                self.wfile.write(b"%x\r\n%s\r\n" % (len(part), part))
            self.wfile.write(b"0\r\n\r\n")
        else:
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)

    def route(self):
        m = re.fullmatch(r"/prefix/api/v1/jobs/(\d+)/(spec|progress|result)", self.path)
        return (SCENARIOS.get(int(m.group(1))), m.group(2)) if m else (None, None)

    def do_GET(self):
        self.record(None)
        scenario, what = self.route()
        if not scenario or what != "spec":
            return self.answer(404, {"error": {"code": "not_found", "message": "no route"}})
        spec_calls[scenario] = spec_calls.get(scenario, 0) + 1
        if scenario == "flaky":
            if spec_calls[scenario] <= 2:
                return self.answer(503, {"error": {"code": "busy", "message": "restarting"}})
            return self.answer(404, {"error": {"code": "no_job", "message": "no such job"}})
        spec = {"lease": 42, "evals": 30, "seed": 5, "checkpoint": None,
                "assembly": json.load(open(assembly))}
        self.answer(200, spec, chunked=True)

    def do_POST(self):
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        self.record(body)
        scenario, what = self.route()
        if what == "progress":
            return self.answer(200, {"stop": "cancel"} if scenario == "cancel" else {})
        self.answer(200, {"result_step": "step-9"}, chunked=True)


srv = http.server.HTTPServer(("127.0.0.1", 0), Handler)
with open(portfile + ".part", "w") as f:
    f.write(str(srv.server_address[1]))
os.rename(portfile + ".part", portfile)
srv.serve_forever()
