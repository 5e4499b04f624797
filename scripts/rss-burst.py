#!/usr/bin/python3
# Peak RSS of a scenepose-server under a burst of large requests (issue 13's memory figures).
# usage: /usr/bin/python3 scripts/rss-burst.py BIN_DIR BUNDLE WORKERS KIND N [server flags...]
#   KIND: full (1920 x 1080 table with boxes, raw depth and colour), bomb (a ~28 kB PNG that
#         claims 4000 x 3000 pixels of constant depth), over (1921 x 1080, one column above the
#         default --max-pixels). Starts the server (--queue max(8, N)), sends N requests at once,
#         samples VmHWM from /proc and prints the peak and the statuses. Needs build/python
#         (the release build's Python stubs) and Debian's python3-grpcio.
import os, sys, time, threading, subprocess, array, zlib, struct, collections
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "build", "python"))
from scenepose.v1 import perception_pb2 as pb, perception_pb2_grpc as pbg
import grpc

bin_dir, bundle, workers, kind, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], int(sys.argv[5])
extra = sys.argv[6:]
port_file = f"/tmp/rss_probe_port_{os.getpid()}"
srv = subprocess.Popen([f"{bin_dir}/scenepose-server", "--models", bundle, "--listen", "127.0.0.1:0", "--port-file",
                        port_file, "--workers", str(workers), "--queue", str(max(8, n)), "--log-level", "warn", *extra])
for _ in range(600):
    if os.path.exists(port_file) and open(port_file).read().strip():
        break
    time.sleep(0.1)
addr = "127.0.0.1:" + open(port_file).read().strip()
ch = grpc.insecure_channel(addr, options=[("grpc.max_send_message_length", 64 << 20), ("grpc.max_receive_message_length", 64 << 20)])
stub = pbg.PerceptionStub(ch)
for _ in range(600):
    try:
        if stub.GetServerInfo(pb.GetServerInfoRequest(), timeout=2).bundle_generation >= 1:
            break
    except grpc.RpcError:
        pass
    time.sleep(0.2)

def status_kb(field):
    for line in open(f"/proc/{srv.pid}/status"):
        if line.startswith(field):
            return int(line.split()[1])

def png16_const(w, h, v):
    raw = b"".join(b"\0" + struct.pack(">H", v) * w for _ in range(h))
    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xffffffff)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)) + \
        chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")

def request(kind, i):
    r = pb.EstimateRequest()
    f = r.frame
    f.frame_id = f"{kind}{i}"
    if kind == "bomb":
        w, h = 4000, 3000
        f.depth.encoding = pb.DepthImage.DEPTH_ENCODING_PNG16
        f.depth.data = BOMB
    else:
        w, h = (1921 if kind == "over" else 1920), 1080
        f.depth.encoding = pb.DepthImage.DEPTH_ENCODING_RAW_UINT16_LE
        f.depth.data = FULL_DEPTH if kind == "full" else bytes(w * h * 2)
        if kind == "full":
            f.color.encoding = pb.ColorImage.COLOR_ENCODING_RAW_RGB8
            f.color.data = FULL_COLOR
    k = f.depth_intrinsics
    k.fx = k.fy = 1400.0 * w / 1920
    k.cx, k.cy, k.width, k.height = w / 2, h / 2, w, h
    f.depth.metres_per_unit = 0.001
    return r

if kind == "bomb":
    BOMB = png16_const(4000, 3000, 800)
    print(f"bomb PNG: {len(BOMB)} bytes")
if kind == "full":
    d = array.array("H")
    for v in range(1080):
        for u in range(1920):
            z = 700 + v // 3  # a table tilting away
            if (u // 160 + v // 160) % 3 == 0 and 300 < v < 900:
                z -= 60 + (u % 160) // 4  # boxes standing on it
            d.append(z)
    FULL_DEPTH = d.tobytes()
    FULL_COLOR = bytes(((u * 7 + v * 3) % 256) for v in range(108) for u in range(1920 * 3)) * 10
codes = collections.Counter()
base = status_kb("VmRSS")
t0 = time.time()
def one(i):
    try:
        stub.Estimate(request(kind, i), timeout=600)
        codes["OK"] += 1
    except grpc.RpcError as e:
        codes[e.code().name] += 1
        if codes[e.code().name] == 1:
            print(f"  {e.code().name}: {e.details()[:200]}")
threads = [threading.Thread(target=one, args=(i,)) for i in range(n)]
for t in threads: t.start()
peak = 0
while any(t.is_alive() for t in threads):
    peak = max(peak, status_kb("VmHWM"))
    time.sleep(0.05)
for t in threads: t.join()
peak = max(peak, status_kb("VmHWM"))
print(f"{kind} x {n}, workers {workers} {' '.join(extra)}: RSS before {base/1024:.0f} MB, peak {peak/1024:.0f} MB, "
      f"{time.time()-t0:.1f} s, statuses {dict(codes)}")
srv.terminate(); srv.wait()
