#!/usr/bin/python3
"""Two scenepose-server replicas behind Debian's nginx with docker/nginx.conf (the file
docker/compose.yaml uses): nginx runs as the current user with its prefix, pid file and
temporary folders in a temporary folder, the configuration's listener and upstream servers
rewritten to loopback addresses. scenepose-client load through nginx must be answered by both
replicas (each has its own bundle id, which the report's served_by names), health must pass
through, and a replica that refuses connections must be skipped (grpc_next_upstream)."""
import argparse
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import unittest

from loopback import free_port, make_demo_fixture, read_json, read_text, run, scaled, start_server

ARGS = None
NGINX = "/usr/sbin/nginx"
NGINX_CONF = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docker", "nginx.conf")


def accepts(port):
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=scaled(0.5)):
            return True
    except OSError:
        return False


def nginx_conf_for(text, listen_port, upstreams):
    """docker/nginx.conf with its listener on 127.0.0.1:listen_port and its upstream servers
    replaced by the given HOST:PORTs; fails when the file no longer has the lines it rewrites."""
    lines = "".join(f"        server {u};\n" for u in upstreams)
    text, n = re.subn(r"^[ \t]*server[ \t]+scenepose-\d+:50051;[ \t]*\n", "", text, flags=re.M)
    if n != 2:
        raise AssertionError(f"{NGINX_CONF}: expected 2 'server scenepose-N:50051;' lines, found {n}")
    text, n = re.subn(r"^([ \t]*upstream[ \t]+scenepose[ \t]*\{[^\n]*\n)", lambda m: m.group(1) + lines, text, flags=re.M)
    if n != 1:
        raise AssertionError(f"{NGINX_CONF}: expected one 'upstream scenepose {{' block, found {n}")
    text, n = re.subn(r"^([ \t]*)listen[ \t]+8080[ \t]+http2;", rf"\g<1>listen 127.0.0.1:{listen_port} http2;", text,
                      flags=re.M)
    if n != 1:
        raise AssertionError(f"{NGINX_CONF}: expected one 'listen 8080 http2;' line, found {n}")
    return text


@unittest.skipUnless(os.access(NGINX, os.X_OK), f"{NGINX} not found: apt-get install nginx-light")
class NginxBalanceTest(unittest.TestCase):
    servers = []
    nginxes = []

    @classmethod
    def start_server(cls, bundle):
        p, addr = start_server(ARGS.bin_dir, bundle, f"{cls.work}/port_{len(cls.servers)}", "--workers", "1")
        cls.servers.append(p)
        return addr

    @classmethod
    def start_nginx(cls, upstreams):
        """nginx on a free loopback port in front of upstreams; returns (port, access log path)."""
        with open(NGINX_CONF) as f:
            template = f.read()
        for attempt in range(3):  # the free port can be taken between free_port() and bind
            prefix = f"{cls.work}/nginx_{len(cls.nginxes)}_{attempt}"
            os.makedirs(prefix)
            port = free_port()
            conf = f"{prefix}/nginx.conf"
            with open(conf, "w") as f:
                f.write(nginx_conf_for(template, port, upstreams))
            access, errors = f"{prefix}/access.log", f"{prefix}/error.log"
            with open(access, "w") as out, open(errors, "w") as err:
                p = subprocess.Popen([NGINX, "-p", prefix + "/", "-e", "stderr", "-c", conf, "-g", "daemon off;"],
                                     stdout=out, stderr=err)
            cls.nginxes.append(p)
            for _ in range(100):
                if p.poll() is not None or accepts(port):
                    break
                time.sleep(0.1)
            if p.poll() is None and accepts(port):
                return port, access
            p.kill()
            p.wait()
            last_error = read_text(errors)
        raise AssertionError(f"nginx did not start:\n{last_error}")

    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.mkdtemp(prefix="scenepose_nginx_")
        make_demo_fixture(ARGS.bin_dir, cls.work, ["replica_a", "replica_b"])
        cls.a = cls.start_server(f"{cls.work}/replica_a")
        cls.b = cls.start_server(f"{cls.work}/replica_b")
        port, cls.access_log = cls.start_nginx([cls.a, cls.b])
        cls.lb = f"127.0.0.1:{port}"

    @classmethod
    def tearDownClass(cls):
        for p in cls.nginxes + cls.servers:
            if p.poll() is None:
                p.terminate()
        for p in cls.nginxes + cls.servers:
            p.wait(timeout=scaled(60))
        shutil.rmtree(cls.work, ignore_errors=True)

    def client(self, server, *args, check=True):
        # Generous: the asan build on a loaded machine takes tens of seconds a frame, and what is
        # tested here is who answers, not how fast (nginx itself waits up to 300 s).
        return run(f"{ARGS.bin_dir}/scenepose-client", "--server", server, "--deadline-ms", "240000", *args,
                   check=check)

    def test_health_through_nginx(self):
        r = self.client(self.lb, "health")
        self.assertEqual(r.returncode, 0)
        self.client(self.lb, "health", "--service", "scenepose.v1.Perception")

    def test_load_is_balanced_over_both_replicas(self):
        out = f"{self.work}/balanced.json"
        r = self.client(self.lb, "load", "--dataset", f"{self.work}/ds", "--requests", "8", "--concurrency", "2",
                        "--warmup", "0", "--json", out)
        j = read_json(out)
        self.assertEqual((j["requests"], j["ok"], j["errors"]), (8, 8, {}), r.stdout)
        self.assertEqual(set(j["served_by"]), {"replica_a", "replica_b"}, j["served_by"])
        self.assertEqual(sum(j["served_by"].values()), 8)
        self.assertTrue(all(n >= 2 for n in j["served_by"].values()), j["served_by"])
        # nginx's access log (docker/nginx.conf's format) names both replicas, with gRPC status 0.
        with open(self.access_log) as f:
            estimates = [line for line in f if "/scenepose.v1.Perception/Estimate" in line]
        self.assertGreaterEqual(len(estimates), 8)
        self.assertEqual({re.search(r"upstream=(\S+)", line).group(1) for line in estimates}, {self.a, self.b})
        self.assertTrue(all("grpc_status=0" in line for line in estimates), estimates)

    def test_replica_refusing_connections_is_skipped(self):
        # Second nginx: replica a and a loopback port nobody listens on. grpc_next_upstream
        # sends the calls that picked the dead one on to replica a.
        port, _ = self.start_nginx([f"127.0.0.1:{free_port()}", self.a])
        out = f"{self.work}/failover.json"
        self.client(f"127.0.0.1:{port}", "load", "--dataset", f"{self.work}/ds", "--requests", "4",
                    "--concurrency", "2", "--warmup", "0", "--json", out)
        j = read_json(out)
        self.assertEqual((j["ok"], j["errors"]), (4, {}))
        self.assertEqual(j["served_by"], {"replica_a": 4})


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin-dir", required=True)
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
