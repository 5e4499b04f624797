#!/usr/bin/python3
"""Loopback integration test with a Python grpcio client generated from the same proto.

Builds a small dataset and bundle with the project's tools, starts scenepose-server, checks
health, sends a BOP frame (PNG bytes straight from the files) and bad input, then stops the
server with SIGTERM. Run with Debian's /usr/bin/python3 (python3-grpcio).
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

from loopback import scaled

ARGS = None


def read_json(path):
    with open(path) as f:
        return json.load(f)


def read_bytes(path):
    with open(path, "rb") as f:
        return f.read()


def read_text(path):
    with open(path) as f:
        return f.read().strip()


def run(*cmd):
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


class PythonClientTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        sys.path.insert(0, ARGS.python_dir)
        global grpc, pb, pb_grpc
        import grpc
        from scenepose.v1 import perception_pb2 as pb
        from scenepose.v1 import perception_pb2_grpc as pb_grpc
        cls.work = tempfile.mkdtemp(prefix="scenepose_py_")
        b = ARGS.bin_dir
        run(f"{b}/scenepose-synth", "--log-level", "warn", "objects", "--set", "demo", "--out", f"{cls.work}/objects")
        run(f"{b}/scenepose-synth", "--log-level", "warn", "scenes", "--objects", f"{cls.work}/objects",
            "--out", f"{cls.work}/ds", "--scenes", "1", "--frames", "1", "--seed", "5")
        run(f"{b}/scenepose-train", "--log-level", "warn", "--objects", f"{cls.work}/objects",
            "--out", f"{cls.work}/bundle", "--bundle-id", "py", "--no-calibration")
        port_file = f"{cls.work}/port"
        cls.server = subprocess.Popen(
            [f"{b}/scenepose-server", "--models", f"{cls.work}/bundle", "--listen", "127.0.0.1:0",
             "--port-file", port_file, "--log-level", "warn"])
        for _ in range(int(scaled(300))):
            if os.path.exists(port_file) and read_text(port_file):
                break
            time.sleep(0.1)
        cls.addr = "127.0.0.1:" + read_text(port_file)
        cls.channel = grpc.insecure_channel(cls.addr, options=[
            ("grpc.max_send_message_length", 64 << 20), ("grpc.max_receive_message_length", 64 << 20)])
        cls.stub = pb_grpc.PerceptionStub(cls.channel)
        # Debian has no grpcio-health-checking for /usr/bin/python3 (and a generated
        # grpc.health package would shadow grpcio's own 'grpc'), so readiness is read from the
        # service itself: UNAVAILABLE until the bundle is loaded.
        for _ in range(int(scaled(300))):
            try:
                cls.stub.ListObjects(pb.ListObjectsRequest(), timeout=scaled(2))
                break
            except grpc.RpcError as e:
                if e.code() != grpc.StatusCode.UNAVAILABLE:
                    raise
            time.sleep(0.1)
        else:
            raise RuntimeError("server never loaded its bundle")

    @classmethod
    def tearDownClass(cls):
        cls.channel.close()
        cls.server.send_signal(signal.SIGTERM)
        code = cls.server.wait(timeout=scaled(60))
        shutil.rmtree(cls.work, ignore_errors=True)
        assert code == 0, f"server exited with {code}"

    def frame_request(self):
        scene = f"{self.work}/ds/test/000001"
        cam = read_json(f"{scene}/scene_camera.json")["0"]
        K = cam["cam_K"]
        req = pb.EstimateRequest()
        f = req.frame
        f.frame_id = "py/0"
        f.depth_intrinsics.fx, f.depth_intrinsics.fy = K[0], K[4]
        f.depth_intrinsics.cx, f.depth_intrinsics.cy = K[2], K[5]
        f.depth_intrinsics.width, f.depth_intrinsics.height = cam["width"], cam["height"]
        f.depth.encoding = pb.DepthImage.DEPTH_ENCODING_PNG16
        f.depth.data = read_bytes(f"{scene}/depth/000000.png")
        f.depth.metres_per_unit = cam["depth_scale"] * 0.001
        f.color.encoding = pb.ColorImage.COLOR_ENCODING_PNG
        f.color.data = read_bytes(f"{scene}/rgb/000000.png")
        gt = read_json(f"{scene}/scene_gt.json")["0"]
        return req, gt

    def test_objects(self):
        r = self.stub.ListObjects(pb.ListObjectsRequest(), timeout=scaled(10))
        self.assertEqual(r.bundle_id, "py")
        self.assertEqual([o.name for o in r.objects], ["link", "node", "hammer", "drill"])

    def test_estimate_finds_the_ground_truth_objects(self):
        req, gt = self.frame_request()
        r = self.stub.Estimate(req, timeout=scaled(60))
        self.assertEqual(r.frame_id, "py/0")
        self.assertEqual(r.bundle_id, "py")
        self.assertGreater(len(r.detections), 0)
        near = 0
        for d in r.detections:
            self.assertEqual(len(d.rotation), 9)
            self.assertTrue(0.0 <= d.score <= 1.0)
            t = (d.translation_m.x, d.translation_m.y, d.translation_m.z)
            for g in gt:
                if g["obj_id"] != d.object_id:
                    continue
                gt_t = [v / 1000.0 for v in g["cam_t_m2c"]]
                if sum((a - b) ** 2 for a, b in zip(t, gt_t)) ** 0.5 < 0.02:
                    near += 1
                    break
        self.assertGreaterEqual(near, len(gt) - 1, f"{near} of {len(gt)} found within 2 cm")

    def test_cpp_client_cli_json_contract(self):
        """scenepose-client (the C++ CLI) against the same server: health, then --json lines."""
        b = ARGS.bin_dir
        health = subprocess.run([f"{b}/scenepose-client", "--server", self.addr, "health"],
                                capture_output=True, text=True, timeout=scaled(60))
        self.assertEqual(health.returncode, 0, health.stderr)
        self.assertEqual(health.stdout.strip(), "SERVING")
        out = subprocess.run([f"{b}/scenepose-client", "--server", self.addr, "--deadline-ms", "60000",
                              "estimate", "--dataset", f"{self.work}/ds", "--json",
                              "--csv", f"{self.work}/results.csv"],
                             capture_output=True, text=True, timeout=scaled(300))
        self.assertEqual(out.returncode, 0, out.stderr)
        lines = [json.loads(l) for l in out.stdout.splitlines() if l.strip()]
        self.assertEqual(len(lines), 1)
        frame = lines[0]
        for key in ("scene_id", "im_id", "detections", "timings_ms", "eval"):
            self.assertIn(key, frame)
        self.assertEqual((frame["scene_id"], frame["im_id"]), (1, 0))
        self.assertEqual(set(frame["eval"]), {"tp", "predictions", "gt"})
        self.assertGreaterEqual(frame["eval"]["tp"], frame["eval"]["gt"] - 1)
        for d in frame["detections"]:
            self.assertEqual(len(d["R"]), 9)
            self.assertEqual(len(d["t_m"]), 3)
            self.assertIn("object_id", d)
            self.assertIn("score", d)
        self.assertIn("register", frame["timings_ms"])
        with open(f"{self.work}/results.csv") as f:
            rows = f.read().splitlines()
        self.assertEqual(rows[0], "scene_id,im_id,obj_id,score,R,t,time")
        self.assertEqual(len(rows) - 1, len(frame["detections"]))
        # The summary line goes to stderr in --json mode.
        self.assertRegex(out.stderr, r"estimate: \d+/\d+ poses correct, precision [0-9.]+, recall [0-9.]+, median \d+ ms/frame")

    def test_bad_input_is_invalid_argument(self):
        req, _ = self.frame_request()
        req.frame.depth_intrinsics.fx = 0
        with self.assertRaises(grpc.RpcError) as e:
            self.stub.Estimate(req, timeout=scaled(30))
        self.assertEqual(e.exception.code(), grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("fx", e.exception.details())
        req, _ = self.frame_request()
        req.frame.depth.encoding = pb.DepthImage.DEPTH_ENCODING_RAW_UINT16_LE
        req.frame.depth.data = b"\0" * 100
        with self.assertRaises(grpc.RpcError) as e:
            self.stub.Estimate(req, timeout=scaled(30))
        self.assertEqual(e.exception.code(), grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("width * height * 2", e.exception.details())
        req, _ = self.frame_request()
        req.object_ids.append(1234)
        with self.assertRaises(grpc.RpcError) as e:
            self.stub.Estimate(req, timeout=scaled(30))
        self.assertEqual(e.exception.code(), grpc.StatusCode.INVALID_ARGUMENT)
        # Still serving.
        req, _ = self.frame_request()
        self.assertEqual(self.stub.Estimate(req, timeout=scaled(60)).frame_id, "py/0")


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin-dir", required=True)
    parser.add_argument("--python-dir", required=True)
    ARGS, rest = parser.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
