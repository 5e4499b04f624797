"""Shared by the Python integration tests that run the project's binaries on loopback: small
file helpers, the demo fixture (procedural objects, a small dataset and bundles with their own
ids, made with scenepose-synth / scenepose-train) and scenepose-server processes on free
ports, waited for until SERVING."""
import json
import os
import shutil
import socket
import subprocess
import time

# A sanitizer build runs several times slower than release: the asan test preset sets
# SCENEPOSE_TIME_SCALE (read by tests/time_scale.h as well), and these tests' waits scale with it.
try:
    TIME_SCALE = min(max(float(os.environ.get("SCENEPOSE_TIME_SCALE", "1")), 0.001), 1000)
except ValueError:
    TIME_SCALE = 1.0


def scaled(seconds):
    """`seconds` times TIME_SCALE."""
    return seconds * TIME_SCALE


def run(*cmd, check=True):
    """Runs a command and returns its CompletedProcess (text); with check, fails on a non-zero exit."""
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=scaled(600))
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def read_json(path):
    with open(path) as f:
        return json.load(f)


def read_text(path):
    with open(path) as f:
        return f.read().strip()


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_demo_fixture(bin_dir, work, bundle_ids):
    """work/objects (the demo set), work/ds (1 scene x 2 frames, seed 5) and one bundle per id in
    work/<id>: the first trained, the others copies with their own bundle_id."""
    run(f"{bin_dir}/scenepose-synth", "--log-level", "warn", "objects", "--set", "demo", "--out", f"{work}/objects")
    run(f"{bin_dir}/scenepose-synth", "--log-level", "warn", "scenes", "--objects", f"{work}/objects",
        "--out", f"{work}/ds", "--scenes", "1", "--frames", "2", "--seed", "5")
    first = bundle_ids[0]
    run(f"{bin_dir}/scenepose-train", "--log-level", "warn", "--objects", f"{work}/objects",
        "--out", f"{work}/{first}", "--bundle-id", first, "--no-calibration")
    for other in bundle_ids[1:]:
        shutil.copytree(f"{work}/{first}", f"{work}/{other}")
        manifest = read_json(f"{work}/{other}/manifest.json")
        manifest["bundle_id"] = other
        with open(f"{work}/{other}/manifest.json", "w") as f:
            json.dump(manifest, f)


def start_server(bin_dir, bundle, port_file, *extra, wait_serving=True):
    """scenepose-server on a free loopback port; returns (process, "127.0.0.1:PORT") once the port
    file is written and, with wait_serving, health answers SERVING."""
    p = subprocess.Popen([f"{bin_dir}/scenepose-server", "--models", bundle, "--listen", "127.0.0.1:0",
                          "--port-file", port_file, "--log-level", "warn", *extra])
    for _ in range(int(scaled(300))):
        if os.path.exists(port_file) and read_text(port_file):
            break
        if p.poll() is not None:
            raise AssertionError(f"scenepose-server --models {bundle} exited with {p.returncode}")
        time.sleep(0.1)
    addr = "127.0.0.1:" + read_text(port_file)
    if wait_serving:
        run(f"{bin_dir}/scenepose-client", "--server", addr, "--deadline-ms", "60000", "health", "--wait")
    return p, addr
