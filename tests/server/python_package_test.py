#!/usr/bin/python3
"""The Python client package (client/python/scenepose_client) against scenepose-server.

Builds a small dataset and bundle with the project's tools, starts scenepose-server and checks
the package's calls (health, objects, info, a BOP frame against its ground truth, bad input,
StreamEstimate and Admin.ReloadBundle when the server has them), its retries on UNAVAILABLE
(nothing listening; a server that comes up during the retries) and its command line. An
in-process grpcio fake server counts attempts exactly and shows the metadata the package sends.
Run with Debian's /usr/bin/python3 (python3-grpcio); --python-dir holds the generated stubs.
"""
import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from concurrent import futures

import loopback
from loopback import free_port, make_demo_fixture, read_json, scaled

ARGS = None
CLIENT_DIR = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..",
                                           "client", "python"))
LINE = re.compile(r"^frame=(\d{6}/\d{6}) object_id=(\d+) name=(\S+) score=([0-9.]+) "
                  r"t_m=(-?[0-9.]+),(-?[0-9.]+),(-?[0-9.]+) "
                  r"q_xyzw=(-?[0-9.]+),(-?[0-9.]+),(-?[0-9.]+),(-?[0-9.]+)$")


def setUpModule():
    sys.path[:0] = [CLIENT_DIR, ARGS.python_dir]
    global grpc, sp, pb, pb_grpc
    import grpc
    import scenepose_client as sp
    pb, pb_grpc = sp.pb, sp.pb_grpc


def near_ground_truth(t, object_id, gt, tol_m=0.02):
    """gt: scene_gt.json entries (cam_t_m2c in millimetres); t in metres."""
    return any(g["obj_id"] == object_id and
               sum((a - b / 1000.0) ** 2 for a, b in zip(t, g["cam_t_m2c"])) ** 0.5 < tol_m
               for g in gt)


def start_server(bin_dir, bundle, listen, port_file=None):
    cmd = [f"{bin_dir}/scenepose-server", "--models", bundle, "--listen", listen, "--log-level", "warn"]
    return subprocess.Popen(cmd + (["--port-file", port_file] if port_file else []))


def stop_server(proc):
    proc.send_signal(signal.SIGTERM)
    return proc.wait(timeout=scaled(60))


class PackageTest(unittest.TestCase):
    """Against a real scenepose-server."""

    @classmethod
    def setUpClass(cls):
        cls.work = tempfile.mkdtemp(prefix="scenepose_pkg_")
        make_demo_fixture(ARGS.bin_dir, cls.work, ["py"])
        cls.ds = f"{cls.work}/ds"
        cls.scene = f"{cls.ds}/test/000001"
        # Admin is off without a token unless asked for on loopback (issue 13).
        cls.server, cls.addr = loopback.start_server(ARGS.bin_dir, f"{cls.work}/py", f"{cls.work}/port",
                                                     "--admin-insecure-loopback", wait_serving=False)
        cls.client = sp.Client(cls.addr, deadline_s=60)
        cls.client.wait_until_serving(timeout_s=scaled(60))

    @classmethod
    def tearDownClass(cls):
        cls.client.close()
        code = stop_server(cls.server)
        shutil.rmtree(cls.work, ignore_errors=True)
        assert code == 0, f"server exited with {code}"

    def gt(self, image_id):
        return read_json(f"{self.scene}/scene_gt.json")[str(image_id)]

    def assert_finds_ground_truth(self, response, image_id):
        gt = self.gt(image_id)
        self.assertGreater(len(response.detections), 0)
        near = 0
        for d in response.detections:
            self.assertEqual(len(d.rotation), 9)
            self.assertTrue(0.0 <= d.score <= 1.0)
            t = (d.translation_m.x, d.translation_m.y, d.translation_m.z)
            near += near_ground_truth(t, d.object_id, gt)
        self.assertGreaterEqual(near, 1, "no detection within 2 cm of a ground-truth object")
        self.assertGreaterEqual(near, len(gt) - 1, f"{near} of {len(gt)} found within 2 cm")

    def cli(self, *args, env_extra=None, timeout=scaled(300)):
        env = dict(os.environ, PYTHONPATH=CLIENT_DIR, SCENEPOSE_PY_STUBS=ARGS.python_dir)
        env.update(env_extra or {})
        return subprocess.run(["/usr/bin/python3", "-m", "scenepose_client", *args], capture_output=True,
                              text=True, timeout=timeout, env=env, cwd=self.work)

    def test_health_is_serving(self):
        self.assertEqual(self.client.health(), "SERVING")
        self.assertEqual(self.client.health("scenepose.v1.Perception"), "SERVING")

    def test_objects_and_info(self):
        r = self.client.list_objects()
        self.assertEqual(r.bundle_id, "py")
        self.assertEqual([o.name for o in r.objects], ["link", "node", "hammer", "drill"])
        self.assertTrue(all(o.diameter_m > 0.01 for o in r.objects))  # metres, not mm
        info = self.client.server_info()
        self.assertEqual(info.bundle_id, "py")
        self.assertIn(info.default_pipeline, info.pipelines)
        self.assertGreaterEqual(info.workers, 1)

    def test_bop_reader_builds_the_request_from_the_files(self):
        self.assertEqual(sp.bop.frames(self.ds), [(1, 0), (1, 1)])
        self.assertEqual(sp.bop.frames(f"{self.ds}/test"), [(1, 0), (1, 1)])
        req = sp.bop.frame_request(self.ds, 1, 1, score_threshold=0.25)
        cam = read_json(f"{self.scene}/scene_camera.json")["1"]
        f = req.frame
        self.assertEqual(f.frame_id, "000001/000001")
        self.assertEqual(req.score_threshold, 0.25)
        k = f.depth_intrinsics
        self.assertEqual((k.fx, k.fy, k.cx, k.cy), (cam["cam_K"][0], cam["cam_K"][4], cam["cam_K"][2], cam["cam_K"][5]))
        self.assertEqual((k.width, k.height), (cam["width"], cam["height"]))
        self.assertEqual(f.depth.encoding, pb.DepthImage.DEPTH_ENCODING_PNG16)
        self.assertAlmostEqual(f.depth.metres_per_unit, cam["depth_scale"] * 0.001)
        with open(f"{self.scene}/depth/000001.png", "rb") as d:
            self.assertEqual(f.depth.data, d.read())
        self.assertEqual(f.color.encoding, pb.ColorImage.COLOR_ENCODING_PNG)
        with open(f"{self.scene}/rgb/000001.png", "rb") as c:
            self.assertEqual(f.color.data, c.read())
        gt = sp.bop.ground_truth(self.ds, 1, 1)
        self.assertEqual([g.object_id for g in gt], [g["obj_id"] for g in self.gt(1)])
        self.assertAlmostEqual(gt[0].translation_m[2], self.gt(1)[0]["cam_t_m2c"][2] / 1000.0)
        with self.assertRaises(FileNotFoundError):
            sp.bop.frame_request(self.ds, 1, 7)
        # cam_R_w2c / cam_t_w2c (mm) go out inverted as camera_to_world (m): applied to the
        # world-to-camera transform they give the identity.
        self.assertTrue(f.HasField("camera_to_world"))
        R, t = cam["cam_R_w2c"], [v / 1000.0 for v in cam["cam_t_w2c"]]
        Rc, tc = list(f.camera_to_world.rotation), f.camera_to_world.translation_m
        tc = [tc.x, tc.y, tc.z]
        for r in range(3):
            for c in range(3):
                self.assertAlmostEqual(sum(Rc[3 * r + k] * R[3 * k + c] for k in range(3)), float(r == c), places=9)
            self.assertAlmostEqual(sum(Rc[3 * r + k] * t[k] for k in range(3)) + tc[r], 0.0, places=9)
        with self.assertRaises(ValueError):
            sp.bop.camera_to_world({"cam_R_w2c": [1, 0, 0], "cam_t_w2c": [0, 0, 0]})
        self.assertIsNone(sp.bop.camera_to_world({"cam_K": [1] * 9}))

    def test_estimate_finds_the_ground_truth_objects(self):
        r = self.client.estimate(sp.bop.frame_request(self.ds, 1, 0), request_id="pkg-estimate-1")
        self.assertEqual(r.frame_id, "000001/000000")
        self.assertEqual(r.bundle_id, "py")
        self.assertEqual(r.request_id, "pkg-estimate-1")
        self.assert_finds_ground_truth(r, 0)

    def test_zero_intrinsics_is_invalid_argument_and_not_retried(self):
        retried = []
        with sp.Client(self.addr, deadline_s=30, on_retry=lambda *a: retried.append(a)) as c:
            req = sp.bop.frame_request(self.ds, 1, 0)
            k = req.frame.depth_intrinsics
            k.fx = k.fy = k.cx = k.cy = 0
            with self.assertRaises(grpc.RpcError) as e:
                c.estimate(req)
        self.assertEqual(e.exception.code(), grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("fx", e.exception.details())
        self.assertEqual(retried, [])

    def test_unavailable_is_retried_then_raised(self):
        """Nothing listens on the port: `retries` attempts, with 0.05 s then 0.1 s between."""
        retried = []
        with sp.Client(f"127.0.0.1:{free_port()}", retries=3, backoff_s=0.05,
                       on_retry=lambda attempt, err, sleep_s: retried.append((attempt, err.code(), sleep_s))) as c:
            start = time.monotonic()
            with self.assertRaises(grpc.RpcError) as e:
                c.estimate(sp.bop.frame_request(self.ds, 1, 0))
            elapsed = time.monotonic() - start
        self.assertEqual(e.exception.code(), grpc.StatusCode.UNAVAILABLE)
        self.assertEqual(retried, [(1, grpc.StatusCode.UNAVAILABLE, 0.05), (2, grpc.StatusCode.UNAVAILABLE, 0.1)])
        self.assertGreaterEqual(elapsed, 0.15)
        self.assertLess(elapsed, 10.0)

    def test_retries_reach_a_server_that_comes_up(self):
        """The server starts after the first failed attempt; the retries reconnect and succeed
        (through "bundle not loaded yet", also UNAVAILABLE)."""
        port, started = free_port(), []

        def start_once(attempt, err, sleep_s):
            if not started:
                started.append(start_server(ARGS.bin_dir, f"{self.work}/py", f"127.0.0.1:{port}"))

        try:
            with sp.Client(f"127.0.0.1:{port}", deadline_s=60, retries=30, backoff_s=0.1,
                           max_backoff_s=0.5, on_retry=start_once) as c:
                r = c.estimate(sp.bop.frame_request(self.ds, 1, 0))
            self.assertEqual(len(started), 1)
            self.assert_finds_ground_truth(r, 0)
        finally:
            if started:
                self.assertEqual(stop_server(started[0]), 0)

    def test_stream_answers_every_frame_in_order(self):
        bad = sp.bop.frame_request(self.ds, 1, 0, frame_id="bad")
        bad.frame.depth_intrinsics.fx = 0
        reqs = [sp.bop.frame_request(self.ds, 1, 0), bad, sp.bop.frame_request(self.ds, 1, 1)]
        # Any RPC error, UNIMPLEMENTED included, fails the test (it once skipped instead).
        out = list(self.client.stream(reqs, timeout_s=scaled(300)))
        self.assertEqual([r.frame_id for r in out], ["000001/000000", "bad", "000001/000001"])
        S = pb.EstimateResponse
        self.assertEqual([r.frame_status for r in out], [S.FRAME_STATUS_OK, S.FRAME_STATUS_ERROR, S.FRAME_STATUS_OK])
        self.assertEqual(out[1].error_code, grpc.StatusCode.INVALID_ARGUMENT.value[0])
        self.assertIn("fx", out[1].error_message)
        self.assert_finds_ground_truth(out[0], 0)
        self.assert_finds_ground_truth(out[2], 1)

    def test_reload_bundle(self):
        before = self.client.server_info().bundle_generation
        r = self.client.reload_bundle()  # an RPC error, UNIMPLEMENTED included, fails the test
        self.assertEqual(r.bundle_id, "py")
        self.assertEqual(r.bundle_generation, before + 1)
        self.assertGreaterEqual(r.load_ms, 0.0)
        with self.assertRaises(grpc.RpcError) as e:
            self.client.reload_bundle(f"{self.work}/no_such_bundle")
        self.assertNotIn(e.exception.code(), (grpc.StatusCode.OK, grpc.StatusCode.UNIMPLEMENTED))
        self.assertEqual(self.client.server_info().bundle_generation, before + 1)  # old one kept
        self.assertEqual(self.client.health(), "SERVING")

    def test_cli_one_frame(self):
        out = self.cli("--server", self.addr, "--dataset", self.ds, "--scene", "1", "--image", "0",
                       "--deadline-s", "60")
        self.assertEqual(out.returncode, 0, out.stderr)
        lines = out.stdout.splitlines()
        direct = self.client.estimate(sp.bop.frame_request(self.ds, 1, 0))  # seed 0: same answer
        self.assertEqual(len(lines), len(direct.detections))
        for line, d in zip(lines, direct.detections):
            m = LINE.match(line)
            self.assertIsNotNone(m, line)
            self.assertEqual((m[1], int(m[2]), m[3]), ("000001/000000", d.object_id, d.object_name))
            t = [float(v) for v in m.group(5, 6, 7)]
            q = [float(v) for v in m.group(8, 9, 10, 11)]
            for a, b in zip(t, (d.translation_m.x, d.translation_m.y, d.translation_m.z)):
                self.assertAlmostEqual(a, b, places=4)
            self.assertAlmostEqual(sum(v * v for v in q), 1.0, places=3)
        found = sum(near_ground_truth([float(v) for v in LINE.match(l).group(5, 6, 7)], int(LINE.match(l)[2]),
                                      self.gt(0)) for l in lines)
        self.assertGreaterEqual(found, 1)
        self.assertRegex(out.stderr, r"000001/000000: \d+ detections, compute \d+ ms, bundle py")

    def test_cli_all_frames_with_token(self):
        with open(f"{self.work}/token", "w") as f:
            f.write("s3cret\n")
        out = self.cli("--server", self.addr, "--dataset", self.ds, "--all", "--token-file", f"{self.work}/token")
        self.assertEqual(out.returncode, 0, out.stderr)
        frames = [LINE.match(l)[1] for l in out.stdout.splitlines()]
        self.assertEqual(sorted(set(frames)), ["000001/000000", "000001/000001"])
        self.assertEqual(len(out.stderr.splitlines()), 2, out.stderr)

    def test_cli_errors(self):
        out = self.cli("--server", f"127.0.0.1:{free_port()}", "--dataset", self.ds, "--all", "--retries", "2")
        self.assertEqual(out.returncode, 1)
        self.assertRegex(out.stderr, r"^UNAVAILABLE: ")
        # A dataset whose camera has zero intrinsics: the server's INVALID_ARGUMENT, named.
        bad = f"{self.work}/bad_ds/000001"
        shutil.copytree(self.scene, bad, ignore=shutil.ignore_patterns("mask_visib", "labels"))
        cam = read_json(f"{bad}/scene_camera.json")
        cam["0"]["cam_K"] = [0.0] * 9
        with open(f"{bad}/scene_camera.json", "w") as f:
            json.dump(cam, f)
        out = self.cli("--server", self.addr, "--dataset", f"{self.work}/bad_ds", "--scene", "1", "--image", "0")
        self.assertEqual(out.returncode, 1)
        self.assertRegex(out.stderr, r"^INVALID_ARGUMENT: .*fx.*\(request sp-")
        self.assertEqual(out.stdout, "")
        out = self.cli("--server", self.addr, "--dataset", self.ds, "--scene", "1")
        self.assertEqual(out.returncode, 2)
        self.assertIn("give --scene N --image N, or --all", out.stderr)

    def test_missing_stubs_are_named(self):
        out = self.cli("--server", self.addr, "--dataset", self.ds, "--all",
                       env_extra={"SCENEPOSE_PY_STUBS": f"{self.work}/no_stubs_here"})
        self.assertEqual(out.returncode, 2)
        self.assertIn("scenepose/v1/perception_pb2.py not found", out.stderr)
        self.assertIn("SCENEPOSE_PY_STUBS", out.stderr)
        self.assertIn("PYTHONPATH", out.stderr)
        self.assertNotIn("Traceback", out.stderr)


class SecureServerTest(unittest.TestCase):
    """Mutual TLS and bearer tokens against scenepose-server --tls-* --auth-token-file
    --admin-token-file (skipped when the server binary has no --tls-cert, or without openssl)."""

    @classmethod
    def setUpClass(cls):
        b = ARGS.bin_dir
        help_text = subprocess.run([f"{b}/scenepose-server", "--help"], capture_output=True, text=True).stdout
        if "--tls-cert" not in help_text or "--admin-token-file" not in help_text:
            raise unittest.SkipTest("this scenepose-server has no --tls-cert / --admin-token-file")
        if not shutil.which("openssl"):
            raise unittest.SkipTest("openssl (to make the test certificates) is not installed")
        cls.work = w = tempfile.mkdtemp(prefix="scenepose_pkg_tls_")
        openssl = ["openssl", "req", "-newkey", "rsa:2048", "-nodes", "-days", "1"]
        subprocess.run(openssl + ["-x509", "-keyout", f"{w}/ca.key", "-out", f"{w}/ca.pem", "-subj", "/CN=test-ca"],
                       check=True, capture_output=True)
        for name, ext in (("server", "subjectAltName=IP:127.0.0.1,DNS:localhost"),
                          ("client", "extendedKeyUsage=clientAuth")):
            with open(f"{w}/{name}.ext", "w") as f:
                f.write(ext + "\n")
            subprocess.run(openssl + ["-keyout", f"{w}/{name}.key", "-out", f"{w}/{name}.csr", "-subj", f"/CN={name}"],
                           check=True, capture_output=True)
            subprocess.run(["openssl", "x509", "-req", "-in", f"{w}/{name}.csr", "-CA", f"{w}/ca.pem", "-CAkey",
                            f"{w}/ca.key", "-CAcreateserial", "-days", "1", "-extfile", f"{w}/{name}.ext",
                            "-out", f"{w}/{name}.pem"], check=True, capture_output=True)
        for name, token in (("token", "user-token"), ("admin_token", "admin-token")):
            with open(f"{w}/{name}", "w") as f:
                f.write(token + "\n")
        make_demo_fixture(b, w, ["tls"])
        cls.server, cls.addr = loopback.start_server(
            b, f"{w}/tls", f"{w}/port", "--tls-cert", f"{w}/server.pem", "--tls-key", f"{w}/server.key",
            "--tls-client-ca", f"{w}/ca.pem", "--auth-token-file", f"{w}/token",
            "--admin-token-file", f"{w}/admin_token", wait_serving=False)
        cls.tls = dict(tls_ca=f"{w}/ca.pem", tls_cert=f"{w}/client.pem", tls_key=f"{w}/client.key")
        with sp.Client(cls.addr, token="user-token", **cls.tls) as c:
            c.wait_until_serving(timeout_s=scaled(60))

    @classmethod
    def tearDownClass(cls):
        code = stop_server(cls.server)
        shutil.rmtree(cls.work, ignore_errors=True)
        assert code == 0, f"server exited with {code}"

    def test_token_and_client_certificate(self):
        with sp.Client(self.addr, deadline_s=60, token="user-token", **self.tls) as c:
            self.assertEqual(c.list_objects().bundle_id, "tls")
            r = c.estimate(sp.bop.frame_request(f"{self.work}/ds", 1, 0))
            gt = read_json(f"{self.work}/ds/test/000001/scene_gt.json")["0"]
            self.assertTrue(any(near_ground_truth((d.translation_m.x, d.translation_m.y, d.translation_m.z),
                                                  d.object_id, gt) for d in r.detections))

    def test_missing_or_wrong_token_is_unauthenticated(self):
        for token in (None, "wrong"):
            with sp.Client(self.addr, token=token, **self.tls) as c, self.assertRaises(grpc.RpcError) as e:
                c.list_objects()
            self.assertEqual(e.exception.code(), grpc.StatusCode.UNAUTHENTICATED, token)

    def test_admin_needs_the_admin_token(self):
        with sp.Client(self.addr, token="user-token", **self.tls) as c, self.assertRaises(grpc.RpcError) as e:
            c.reload_bundle()
        self.assertEqual(e.exception.code(), grpc.StatusCode.UNAUTHENTICATED)
        with sp.Client(self.addr, token="user-token", admin_token="admin-token", **self.tls) as c:
            self.assertEqual(c.reload_bundle().bundle_id, "tls")
            self.assertEqual(c.list_objects().bundle_id, "tls")

    def test_no_client_certificate_is_refused(self):
        with sp.Client(self.addr, retries=1, token="user-token", tls_ca=self.tls["tls_ca"]) as c:
            with self.assertRaises(grpc.RpcError) as e:
                c.list_objects()
        self.assertEqual(e.exception.code(), grpc.StatusCode.UNAVAILABLE)

    def test_cli_over_tls(self):
        env = dict(os.environ, PYTHONPATH=CLIENT_DIR, SCENEPOSE_PY_STUBS=ARGS.python_dir)
        out = subprocess.run(["/usr/bin/python3", "-m", "scenepose_client", "--server", self.addr,
                              "--dataset", f"{self.work}/ds", "--all", "--token-file", f"{self.work}/token",
                              "--tls-ca", self.tls["tls_ca"], "--tls-cert", self.tls["tls_cert"],
                              "--tls-key", self.tls["tls_key"], "--deadline-s", "60"],
                             capture_output=True, text=True, timeout=scaled(300), env=env, cwd=self.work)
        self.assertEqual(out.returncode, 0, out.stderr)
        lines = out.stdout.splitlines()
        self.assertGreater(len(lines), 0)
        self.assertTrue(all(LINE.match(l) for l in lines), lines)


class FakeServerTest(unittest.TestCase):
    """An in-process grpcio server that fails on demand and records what it receives."""

    @classmethod
    def setUpClass(cls):
        test = cls

        class Perception(pb_grpc.PerceptionServicer):
            def Estimate(self, request, context):
                test.metadata.append(dict(context.invocation_metadata()))
                if test.failures:
                    context.abort(test.failures.pop(0), "injected")
                return pb.EstimateResponse(frame_id=request.frame.frame_id)

            def StreamEstimate(self, request_iterator, context):
                test.metadata.append(dict(context.invocation_metadata()))
                for r in request_iterator:
                    yield pb.EstimateResponse(frame_id=r.frame.frame_id)

        class Admin(pb_grpc.AdminServicer):
            def ReloadBundle(self, request, context):
                test.metadata.append(dict(context.invocation_metadata()))
                return pb.ReloadBundleResponse(bundle_id="fake:" + request.models_dir, bundle_generation=2)

        cls.server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
        pb_grpc.add_PerceptionServicer_to_server(Perception(), cls.server)
        pb_grpc.add_AdminServicer_to_server(Admin(), cls.server)
        cls.addr = f"127.0.0.1:{cls.server.add_insecure_port('127.0.0.1:0')}"
        cls.server.start()

    @classmethod
    def tearDownClass(cls):
        cls.server.stop(grace=None)

    def setUp(self):
        type(self).metadata, type(self).failures = [], []

    def request(self, frame_id="f"):
        req = pb.EstimateRequest()
        req.frame.frame_id = frame_id
        return req

    def test_unavailable_is_retried_up_to_retries_attempts(self):
        U = grpc.StatusCode.UNAVAILABLE
        with sp.Client(self.addr, retries=3, backoff_s=0.01) as c:
            type(self).failures = [U, U]
            self.assertEqual(c.estimate(self.request("ok")).frame_id, "ok")
            self.assertEqual(len(self.metadata), 3)
            type(self).metadata, type(self).failures = [], [U] * 5
            with self.assertRaises(grpc.RpcError) as e:
                c.estimate(self.request())
            self.assertEqual(e.exception.code(), U)
            self.assertEqual(len(self.metadata), 3)

    def test_other_codes_are_not_retried(self):
        for code in (grpc.StatusCode.RESOURCE_EXHAUSTED, grpc.StatusCode.DEADLINE_EXCEEDED,
                     grpc.StatusCode.INVALID_ARGUMENT):
            type(self).metadata, type(self).failures = [], [code]
            with sp.Client(self.addr, retries=5, backoff_s=0.01) as c, self.assertRaises(grpc.RpcError) as e:
                c.estimate(self.request())
            self.assertEqual(e.exception.code(), code)
            self.assertEqual(len(self.metadata), 1, code)

    def test_token_request_id_and_metadata_are_sent(self):
        with sp.Client(self.addr, token="tok", admin_token="admintok", request_id="rid-1",
                       metadata={"x-extra": "1"}) as c:
            c.estimate(self.request())
            c.estimate(self.request(), request_id="rid-2")
            r = c.reload_bundle("/models/b")
        self.assertEqual(r.bundle_id, "fake:/models/b")
        first, second, admin = self.metadata
        self.assertEqual((first["authorization"], first["x-request-id"], first["x-extra"]), ("Bearer tok", "rid-1", "1"))
        self.assertEqual(second["x-request-id"], "rid-2")
        self.assertEqual(admin["authorization"], "Bearer admintok")
        with sp.Client(self.addr) as c:
            c.estimate(self.request())
        self.assertNotIn("authorization", self.metadata[-1])
        self.assertNotIn("x-request-id", self.metadata[-1])

    def test_stream_yields_in_order_and_can_stop_early(self):
        with sp.Client(self.addr, token="tok") as c:
            out = [r.frame_id for r in c.stream(self.request(str(i)) for i in range(5))]
            self.assertEqual(out, ["0", "1", "2", "3", "4"])
            self.assertEqual(self.metadata[0]["authorization"], "Bearer tok")

            def endless():
                i = 0
                while True:
                    yield self.request(str(i))
                    i += 1

            stream = c.stream(endless())
            self.assertEqual([next(stream).frame_id for _ in range(3)], ["0", "1", "2"])
            stream.close()  # cancels the call; the endless sender stops


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin-dir", required=True)
    parser.add_argument("--python-dir", required=True)
    ARGS, rest = parser.parse_known_args()
    ARGS.python_dir = os.path.abspath(ARGS.python_dir)  # the CLI subprocesses run elsewhere
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
