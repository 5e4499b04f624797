#!/usr/bin/python3
"""scenepose-client view in a real browser: a scenepose-server process on loopback, the viewer
streaming a rendered dataset to it, and Debian's headless chromium loading the page. The page's
detections table must list what the viewer's JSON says (and only those above a threshold given
in the address), the frame must not be blank, the label panel must appear when asked for, a
dead server must be reported on the page, and bad flags must fail with exit code 2. A
screenshot is saved beside the build (not committed)."""
import argparse
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
import unittest
import urllib.error
import urllib.request
from html.parser import HTMLParser

from loopback import free_port, make_demo_fixture, run, scaled, start_server

ARGS = None


def get(url, method="GET"):
    req = urllib.request.Request(url, method=method)
    with urllib.request.urlopen(req, timeout=scaled(30)) as r:
        return r.status, r.headers.get("Content-Type", ""), r.read()


def state(base):
    return json.loads(get(f"{base}/state")[2])


def wait_for(what, condition, timeout=scaled(240)):
    end = time.time() + timeout
    while time.time() < end:
        value = condition()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


def jpeg_size(data):
    """(width, height) from a JPEG's SOF marker."""
    assert data[:2] == b"\xff\xd8", "not a JPEG"
    i = 2
    while i + 9 < len(data):
        if data[i] != 0xFF:
            i += 1
            continue
        marker, length = data[i + 1], struct.unpack(">H", data[i + 2:i + 4])[0]
        if marker in (0xC0, 0xC1, 0xC2):
            h, w = struct.unpack(">HH", data[i + 5:i + 9])
            return w, h
        i += 2 + length
    raise AssertionError("no SOF marker")


def chromium(*args):
    return subprocess.run([shutil.which("chromium"), "--headless", "--no-sandbox", "--disable-gpu",
                           "--hide-scrollbars", "--no-first-run", "--disable-dev-shm-usage",
                           f"--user-data-dir={ARGS.work}/chromium-profile", *args],
                          capture_output=True, text=True, timeout=scaled(180))


class Dom(HTMLParser):
    """The parts of the page the test reads: the detections rows, the frame statistics, the
    error banner."""

    def __init__(self):
        super().__init__()
        self.rows, self.table, self.stats, self.error = [], {}, {}, ""
        self._in_body = self._in_error = False
        self._row = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table" and a.get("id") == "detections":
            self.table = a
        elif tag == "tbody" and self.table and not self.rows and self._row is None:
            self._in_body = True
        elif tag == "tr" and self._in_body:
            self._row = {"attrs": a, "cells": []}
        elif tag == "td" and self._row is not None:
            self._row["cells"].append("")
        elif a.get("id") == "frame-stats":
            self.stats = a
        elif a.get("id") == "error":
            self._in_error = True

    def handle_endtag(self, tag):
        if tag == "tr" and self._row is not None:
            self.rows.append(self._row)
            self._row = None
        elif tag == "tbody":
            self._in_body = False
        elif tag == "div":
            self._in_error = False

    def handle_data(self, data):
        if self._row is not None and self._row["cells"]:
            self._row["cells"][-1] += data
        if self._in_error:
            self.error += data


def dump_dom(url):
    r = chromium("--virtual-time-budget=6000", "--dump-dom", url)
    if r.returncode != 0:
        raise AssertionError(f"chromium --dump-dom {url} failed ({r.returncode}):\n{r.stderr[-2000:]}")
    d = Dom()
    d.feed(r.stdout)
    return d


class ViewBrowserTest(unittest.TestCase):
    views = []

    @classmethod
    def setUpClass(cls):
        cls.work = ARGS.work
        make_demo_fixture(ARGS.bin_dir, cls.work, ["view_bundle"])
        cls.server, cls.addr = start_server(ARGS.bin_dir, f"{cls.work}/view_bundle", f"{cls.work}/port")

    @classmethod
    def tearDownClass(cls):
        for p in cls.views + [cls.server]:
            if p.poll() is None:
                p.terminate()
        for p in cls.views + [cls.server]:
            p.wait(timeout=scaled(60))

    def start_view(self, *args, server=None):
        port = free_port()
        log = f"{self.work}/view_{port}.log"
        with open(log, "w") as out:  # the child keeps its own descriptor
            p = subprocess.Popen([f"{ARGS.bin_dir}/scenepose-client", "--server", server or self.addr,
                                  "--deadline-ms", "240000", "view", "--listen", f"127.0.0.1:{port}", *args],
                                 stdout=out, stderr=subprocess.STDOUT)
        self.views.append(p)
        base = f"http://127.0.0.1:{port}"

        def up():
            if p.poll() is not None:
                with open(log) as f:
                    raise AssertionError(f"view exited with {p.returncode}: {f.read()}")
            try:
                return state(base)
            except (urllib.error.URLError, ConnectionError):
                return None
        wait_for("the viewer's page", up, timeout=scaled(60))
        return p, base

    def stop_view(self, p):
        p.terminate()
        self.assertEqual(p.wait(timeout=scaled(60)), 0, "SIGTERM stops the viewer cleanly")

    def test_the_page_lists_what_the_json_says(self):
        p, base = self.start_view("--dataset", f"{self.work}/ds", "--fps", "4")
        wait_for("a first answer", lambda: state(base)["answered"] >= 1)
        # Paused, the page and the JSON describe the same frame.
        self.assertEqual(get(f"{base}/control?action=pause", "POST")[0], 200)
        # A frame in flight when pausing still lands: wait for its answer (ppf takes a second or
        # two on a loaded machine), not for a fixed time.
        wait_for("the frame in flight to land", lambda: (lambda t: t["answered"] >= t["sent"])(state(base)), timeout=scaled(120))
        s = state(base)
        self.assertTrue(s["paused"])
        frame = s["frame"]
        self.assertGreater(len(frame["detections"]), 0, "the demo scene has objects the baseline finds")
        dom = dump_dom(f"{base}/")
        self.assertEqual(dom.table.get("data-seq"), str(frame["seq"]))
        shown = [r for r in dom.rows if "missed" not in r["attrs"].get("class", "")]
        missed = [r for r in dom.rows if "missed" in r["attrs"].get("class", "")]
        self.assertEqual([int(r["attrs"]["data-object-id"]) for r in shown],
                         [d["object_id"] for d in frame["detections"]])
        for row, d in zip(shown, frame["detections"]):
            self.assertEqual(row["cells"][1], d["name"])
            self.assertEqual(row["cells"][2], f"{d['score']:.2f}")
            self.assertEqual(row["cells"][5], f"{d['t_m'][2]:.3f}")
            self.assertEqual(row["attrs"].get("class", ""), d["verdict"], "correct / wrong from the ground truth")
        self.assertEqual(len(missed), len(frame["missed"]))
        self.assertTrue(frame["has_ground_truth"])
        # The image arrived and is not blank.
        self.assertEqual(dom.stats.get("data-width"), "640")
        self.assertGreater(float(dom.stats.get("data-std", "0")), 5.0)
        self.assertEqual(dom.error.strip(), "")
        # The threshold filters on the page: only detections at or above it are listed.
        scores = sorted(d["score"] for d in frame["detections"])
        cut = (scores[0] + scores[-1]) / 2 if scores[0] < scores[-1] else scores[0] + 0.005
        dom = dump_dom(f"{base}/?min_score={cut:.3f}")
        listed = [r for r in dom.rows if "missed" not in r["attrs"].get("class", "")]
        self.assertEqual(len(listed), sum(d["score"] >= float(f"{cut:.3f}") for d in frame["detections"]))
        self.assertTrue(all(float(r["attrs"]["data-score"]) >= float(f"{cut:.3f}") for r in listed))
        # The overlay endpoint: a JPEG of the frame; the label panel doubles its width once asked for.
        status, ctype, data = get(f"{base}/frame.jpg?labels=0")
        self.assertEqual((status, ctype), (200, "image/jpeg"))
        self.assertEqual(jpeg_size(data), (640, 480))
        self.assertEqual(get(f"{base}/control?action=labels_on", "POST")[0], 200)
        self.assertEqual(get(f"{base}/control?action=step", "POST")[0], 200)
        seq = frame["seq"]
        wait_for("the stepped frame", lambda: (state(base)["frame"] or {}).get("seq", 0) > seq)
        self.assertTrue(state(base)["frame"]["has_labels"])
        self.assertEqual(jpeg_size(get(f"{base}/frame.jpg?labels=1")[2]), (1280, 480))
        # Bad requests are refused, not crashed on.
        for bad in ("/control?action=explode", "/frame.jpg?min_score=abc"):
            with self.assertRaises(urllib.error.HTTPError) as e:
                get(f"{base}{bad}", "POST" if bad.startswith("/control") else "GET")
            self.assertEqual(e.exception.code, 400, bad)
        # A screenshot for people (not committed), then: closing the page stops nothing.
        shot = os.path.join(ARGS.out_dir, "view_screenshot.png")
        r = chromium("--window-size=1400,900", "--virtual-time-budget=6000", f"--screenshot={shot}", f"{base}/")
        self.assertEqual(r.returncode, 0, r.stderr[-2000:])
        self.assertGreater(os.path.getsize(shot), 20000)
        print(f"screenshot: {shot}")
        get(f"{base}/control?action=play", "POST")
        sent = state(base)["sent"]
        wait_for("frames after the browser closed", lambda: state(base)["sent"] > sent + 1)
        self.stop_view(p)

    def test_tracking_stream_carries_track_ids(self):
        p, base = self.start_view("--dataset", f"{self.work}/ds", "--fps", "0", "--track")
        wait_for("two answers", lambda: state(base)["answered"] >= 2)
        dets = state(base)["frame"]["detections"]
        self.assertGreater(len(dets), 0)
        self.assertTrue(all(d["track_id"] > 0 for d in dets))
        self.stop_view(p)

    def test_a_folder_of_frames_once(self):
        """--frames DIR: depth/*.png with rgb/ images of the same names, in name order; --once
        stops after one pass and keeps the last frame on the page."""
        scene = f"{self.work}/ds/test/000001"
        with open(f"{scene}/scene_camera.json") as f:
            cam = json.load(f)["0"]
        folder = f"{self.work}/frames"
        for sub in ("depth", "rgb"):
            os.makedirs(f"{folder}/{sub}", exist_ok=True)
            for name in sorted(os.listdir(f"{scene}/{sub}")):
                shutil.copy(f"{scene}/{sub}/{name}", f"{folder}/{sub}/cam_{name}")
        n = len(os.listdir(f"{folder}/depth"))
        k = cam["cam_K"]
        p, base = self.start_view("--frames", folder, "--once", "--fps", "0",
                                  "--intrinsics", f"{k[0]},{k[4]},{k[2]},{k[5]}",
                                  "--depth-scale", str(0.001 * cam["depth_scale"]))
        wait_for("one pass", lambda: state(base)["status"].startswith("done"))
        s = state(base)
        self.assertEqual((s["sent"], s["answered"], s["frames"]), (n, n, n))
        self.assertEqual(s["frame"]["frame_id"], f"cam_{sorted(os.listdir(f'{scene}/depth'))[-1]}")
        self.assertFalse(s["frame"]["has_ground_truth"])
        self.assertGreater(len(s["frame"]["detections"]), 0)
        time.sleep(1)
        self.assertEqual(state(base)["sent"], n, "nothing is sent after the one pass")
        self.stop_view(p)
        # A corrupt last frame is reported on the page, and the one pass still ends.
        with open(f"{folder}/depth/zz_broken.png", "wb") as f:
            f.write(b"\x89PNG not really")
        p, base = self.start_view("--frames", folder, "--once", "--fps", "0",
                                  "--intrinsics", f"{k[0]},{k[4]},{k[2]},{k[5]}")
        wait_for("one pass over a folder with a corrupt frame", lambda: state(base)["status"].startswith("done"))
        s = state(base)
        self.assertEqual((s["sent"], s["answered"], s["frames"]), (n, n, n + 1))
        self.assertIn("zz_broken.png", s["error"])
        self.stop_view(p)

    def test_an_unreachable_server_is_shown_on_the_page(self):
        p, base = self.start_view("--dataset", f"{self.work}/ds", server=f"127.0.0.1:{free_port()}")
        err = wait_for("the stream error", lambda: state(base)["error"], timeout=scaled(60))
        self.assertIn("UNAVAILABLE", err)
        self.assertEqual(state(base)["answered"], 0)
        dom = dump_dom(f"{base}/")
        self.assertIn("UNAVAILABLE", dom.error)
        self.stop_view(p)

    def test_bad_flags_exit_with_2(self):
        client = f"{ARGS.bin_dir}/scenepose-client"
        busy = free_port()
        with socket.socket() as s:
            s.bind(("127.0.0.1", busy))
            s.listen()
            for args, says in ((["--listen", "nonsense"], "HOST:PORT"),
                               (["--listen", "127.0.0.1:70000"], "HOST:PORT"),
                               (["--fps", "-1"], "--fps"),
                               (["--listen", f"127.0.0.1:{busy}"], "cannot listen")):
                r = run(client, "--server", self.addr, "view", "--dataset", f"{self.work}/ds", *args, check=False)
                self.assertEqual(r.returncode, 2, args)
                self.assertIn(says, r.stderr, args)
        r = run(client, "--server", self.addr, "view", "--listen", f"127.0.0.1:{free_port()}", check=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("no frames", r.stderr)
        r = run(client, "--server", self.addr, "view", "--frames", f"{self.work}/nowhere", check=False)
        self.assertEqual(r.returncode, 2)
        self.assertIn("not a folder", r.stderr)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--bin-dir", required=True)
    parser.add_argument("--out-dir", required=True, help="where the screenshot goes")
    ARGS, rest = parser.parse_known_args()
    ARGS.work = tempfile.mkdtemp(prefix="scenepose_view_")
    try:
        unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
    finally:
        shutil.rmtree(ARGS.work, ignore_errors=True)
