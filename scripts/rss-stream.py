#!/usr/bin/python3
# A client that sends newest_only frames on one StreamEstimate and never reads (issue 13 item 3):
# the server's RSS each second and scenepose_stream_buffered_max at the end.
# usage: /usr/bin/python3 scripts/rss-stream.py BIN_DIR BUNDLE SECONDS [server flags...]
#   e.g. --stream-buffer 100000 to see what an unbounded stream held.
import os, sys, time, threading, subprocess, struct, urllib.request
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build", "python"))
from scenepose.v1 import perception_pb2 as pb, perception_pb2_grpc as pbg
import grpc
bin_dir, bundle, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
extra = sys.argv[4:]
pf, mf = f"/tmp/sp_port_{os.getpid()}", f"/tmp/sp_mport_{os.getpid()}"
srv = subprocess.Popen([f"{bin_dir}/scenepose-server", "--models", bundle, "--listen", "127.0.0.1:0", "--port-file", pf,
                        "--workers", "1", "--metrics-listen", "127.0.0.1:0", "--metrics-port-file", mf,
                        "--log-level", "warn", *extra])
for _ in range(600):
    if os.path.exists(pf) and open(pf).read().strip() and os.path.exists(mf) and open(mf).read().strip():
        break
    time.sleep(0.1)
ch = grpc.insecure_channel("127.0.0.1:" + open(pf).read().strip())
stub = pbg.PerceptionStub(ch)
for _ in range(600):
    try:
        if stub.GetServerInfo(pb.GetServerInfoRequest(), timeout=2).bundle_generation >= 1: break
    except grpc.RpcError: pass
    time.sleep(0.2)
def rss():
    for l in open(f"/proc/{srv.pid}/status"):
        if l.startswith("VmRSS"): return int(l.split()[1]) / 1024
def metric(name):
    t = urllib.request.urlopen("http://127.0.0.1:" + open(mf).read().strip() + "/metrics").read().decode()
    for l in t.splitlines():
        if l.startswith(name + " "): return float(l.split()[1])
w, h = 64, 48
r = pb.EstimateRequest(newest_only=True)
f = r.frame
k = f.depth_intrinsics
k.fx = k.fy = 60; k.cx, k.cy, k.width, k.height = w / 2, h / 2, w, h
f.depth.encoding = pb.DepthImage.DEPTH_ENCODING_RAW_UINT16_LE
f.depth.metres_per_unit = 0.001
f.depth.data = struct.pack("<%dH" % (w * h), *[700 + (i % w) for i in range(w * h)])
sent = [0]
stop = [False]
def gen():
    while not stop[0]:
        sent[0] += 1
        r.frame.frame_id = str(sent[0])
        yield r
call = stub.StreamEstimate(gen(), timeout=seconds + 30)
base = rss()
t0 = time.time()
samples = []
while time.time() - t0 < seconds:
    time.sleep(1)
    samples.append((round(time.time() - t0), round(rss()), sent[0]))
stop[0] = True
print(f"{' '.join(extra) or 'defaults'}: RSS {base:.0f} MB before; (s, MB, frames sent): {samples[::max(1, len(samples)//6)] + samples[-1:]}; "
      f"stream_buffered_max {metric('scenepose_stream_buffered_max')}")
call.cancel()
srv.terminate(); srv.wait()
