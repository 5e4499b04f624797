#!/usr/bin/python3
"""scenepose-client load against real scenepose-server processes on loopback: the JSON and CSV
reports, a concurrency sweep, round-robin over two replicas (each with its own bundle id, so
the report shows who answered), and open-loop overload answered with RESOURCE_EXHAUSTED."""
import argparse
import shutil
import sys
import tempfile
import unittest

from loopback import make_demo_fixture, read_json, read_text, run, scaled, start_server

ARGS = None


class LoadClientTest(unittest.TestCase):
    servers = []

    @classmethod
    def start_server(cls, bundle, *extra):
        p, addr = start_server(ARGS.bin_dir, bundle, f"{cls.work}/port_{len(cls.servers)}", *extra)
        cls.servers.append(p)
        return addr

    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.mkdtemp(prefix="scenepose_load_")
        make_demo_fixture(ARGS.bin_dir, cls.work, ["replica_a", "replica_b"])
        cls.a = cls.start_server(f"{cls.work}/replica_a", "--workers", "2")
        cls.b = cls.start_server(f"{cls.work}/replica_b", "--workers", "1")
        cls.small = cls.start_server(f"{cls.work}/replica_a", "--workers", "1", "--queue", "1")

    @classmethod
    def tearDownClass(cls):
        for p in cls.servers:
            p.terminate()
        for p in cls.servers:
            p.wait(timeout=scaled(60))
        shutil.rmtree(cls.work, ignore_errors=True)

    def load(self, server, *args, check=True):
        # 240 s deadlines: under the asan build beside other jobs a frame took over the default
        # 30 s; these tests check counts and report fields, not speed.
        return run(f"{ARGS.bin_dir}/scenepose-client", "--server", server, "--deadline-ms", "240000", "load",
                   "--dataset", f"{self.work}/ds", *args, check=check)

    def test_closed_loop_report(self):
        out = f"{self.work}/closed.json"
        r = self.load(self.a, "--concurrency", "2", "--requests", "6", "--warmup", "0.2", "--json", out)
        self.assertIn("concurrency 2: 6 requests, 6 OK", r.stdout)
        j = read_json(out)
        for key in ("requests", "ok", "errors", "duration_s", "throughput_rps", "latency_ms", "server_queue_ms",
                    "server_compute_ms"):
            self.assertIn(key, j)
        self.assertEqual((j["requests"], j["ok"], j["errors"]), (6, 6, {}))
        lat = j["latency_ms"]
        self.assertEqual(set(lat), {"p50", "p90", "p95", "p99", "max"})
        self.assertTrue(0 < lat["p50"] <= lat["p90"] <= lat["p95"] <= lat["p99"] <= lat["max"])
        self.assertEqual(set(j["server_compute_ms"]), {"p50", "p90", "p99"})
        # The server's compute time is part of what the client waits for.
        self.assertTrue(0 < j["server_compute_ms"]["p50"] <= lat["p50"])
        self.assertAlmostEqual(j["throughput_rps"], j["ok"] / j["duration_s"], places=6)
        self.assertEqual(j["served_by"], {"replica_a": 6})

    def test_sweep_writes_one_row_per_level(self):
        js, csv = f"{self.work}/sweep.json", f"{self.work}/sweep.csv"
        self.load(self.a, "--sweep", "1,2", "--requests", "4", "--warmup", "0", "--json", js, "--csv", csv)
        sweep = read_json(js)["sweep"]
        self.assertEqual([p["concurrency"] for p in sweep], [1, 2])
        self.assertTrue(all(p["ok"] == 4 for p in sweep))
        rows = read_text(csv).split("\n")
        self.assertEqual(len(rows), 3)
        self.assertTrue(rows[0].startswith("concurrency,rate,requests,ok,errors,duration_s,throughput_rps"))
        self.assertTrue(rows[2].startswith("2,0,4,4,0,"))

    def test_round_robin_over_two_replicas(self):
        out = f"{self.work}/rr.json"
        self.load(f"{self.a},{self.b}", "--concurrency", "2", "--requests", "8", "--warmup", "0", "--json", out)
        j = read_json(out)
        self.assertEqual(j["ok"], 8)
        self.assertEqual(set(j["served_by"]), {"replica_a", "replica_b"})
        self.assertTrue(all(n >= 2 for n in j["served_by"].values()), j["served_by"])

    def test_open_loop_overload_is_refused_not_queued(self):
        # One worker and one queue slot against arrivals far above its rate.
        out = f"{self.work}/overload.json"
        self.load(self.small, "--rate", "40", "--poisson", "--duration", "1.5", "--warmup", "0", "--json", out)
        j = read_json(out)
        self.assertEqual(j["requests"], j["ok"] + sum(j["errors"].values()))
        self.assertGreater(j["errors"].get("RESOURCE_EXHAUSTED", 0), 0)
        self.assertGreater(j["ok"], 0)
        self.assertEqual(set(j["errors"]) - {"RESOURCE_EXHAUSTED"}, set())
        # Admitted requests wait for at most the one queued ahead of them.
        self.assertLess(j["server_queue_ms"]["p99"], 3 * j["server_compute_ms"]["p99"] + 50)

    def test_an_explicit_duration_bounds_a_request_budget(self):
        # 50 frames take about 20 s here; --duration 1 ends the phase first. Without --duration,
        # --requests alone runs to its count however slow the server (the asan build is).
        out = f"{self.work}/bounded.json"
        self.load(self.a, "--concurrency", "1", "--requests", "50", "--duration", "1", "--warmup", "0", "--json", out)
        j = read_json(out)
        self.assertGreater(j["requests"], 0)
        self.assertLess(j["requests"], 50)
        self.assertEqual(j["errors"], {})

    def test_bad_arguments(self):
        r = self.load(self.a, "--rate", "-1", check=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("--rate must be >= 0", r.stderr)
        r = self.load(self.a, "--poisson", check=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("--poisson needs --rate", r.stderr)
        r = self.load(self.a, "--sweep", "0,2", check=False)
        self.assertEqual(r.returncode, 2)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin-dir", required=True)
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
