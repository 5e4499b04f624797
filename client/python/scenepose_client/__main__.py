"""python3 -m scenepose_client: send BOP frames to a scenepose server, one line per detection.

    /usr/bin/python3 -m scenepose_client --server 127.0.0.1:50051 --dataset /tmp/ds --all

stdout, per detection: frame=SSSSSS/IIIIII object_id=N name=NAME score=S
t_m=X,Y,Z (metres, camera frame) q_xyzw=X,Y,Z,W (object-to-camera rotation).
stderr: one summary line per frame. Exit 0 when every frame was answered; on a gRPC error it
prints "STATUS_NAME: message" and exits 1 (2 for bad arguments or an unreadable dataset).
"""
import argparse
import sys

import grpc

from . import bop
from ._stubs import StubsNotFoundError
from .client import Client


def _parse(argv):
    p = argparse.ArgumentParser(prog="python3 -m scenepose_client", description=__doc__.split("\n")[0])
    p.add_argument("--server", default="127.0.0.1:50051", help="gRPC target HOST:PORT")
    p.add_argument("--dataset", required=True, help="BOP dataset root or split folder")
    p.add_argument("--split", default=None, help="split of a BOP root (default: test, or the only one)")
    p.add_argument("--scene", type=int, help="scene id (with --image)")
    p.add_argument("--image", type=int, help="image id (with --scene)")
    p.add_argument("--all", action="store_true", help="every frame of the split")
    p.add_argument("--token-file", help="file holding the bearer token")
    p.add_argument("--tls-ca", help="PEM root certificate: TLS instead of plaintext")
    p.add_argument("--tls-cert", help="PEM client certificate (mutual TLS, with --tls-key)")
    p.add_argument("--tls-key", help="PEM client private key")
    p.add_argument("--deadline-s", type=float, default=30.0, help="deadline per attempt, seconds")
    p.add_argument("--retries", type=int, default=3, help="attempts in total on UNAVAILABLE")
    p.add_argument("--pipeline", default="", help="pipeline name (default: the server's)")
    a = p.parse_args(argv)
    single = (a.scene, a.image) != (None, None)
    if a.all == single or None in (a.scene, a.image) and single:
        p.error("give --scene N --image N, or --all")
    if bool(a.tls_cert) != bool(a.tls_key):
        p.error("--tls-cert and --tls-key go together")
    if a.deadline_s <= 0 or a.retries < 1:
        p.error("--deadline-s must be > 0 and --retries >= 1")
    return a


def _print_detections(frame_id, response):
    for d in response.detections:
        t, q = d.translation_m, d.quaternion
        print(f"frame={frame_id} object_id={d.object_id} name={d.object_name} score={d.score:.4f} "
              f"t_m={t.x:.5f},{t.y:.5f},{t.z:.5f} q_xyzw={q.x:.5f},{q.y:.5f},{q.z:.5f},{q.w:.5f}")


def main(argv=None):
    a = _parse(argv)
    try:
        token = None
        if a.token_file:
            with open(a.token_file) as f:
                token = f.read().strip()
        ids = bop.frames(a.dataset, a.split) if a.all else [(a.scene, a.image)]
        with Client(a.server, deadline_s=a.deadline_s, retries=a.retries, token=token,
                    tls_ca=a.tls_ca, tls_cert=a.tls_cert, tls_key=a.tls_key) as client:
            for scene_id, image_id in ids:
                req = bop.frame_request(a.dataset, scene_id, image_id, split=a.split, pipeline=a.pipeline)
                r = client.estimate(req)
                _print_detections(req.frame.frame_id, r)
                print(f"{req.frame.frame_id}: {len(r.detections)} detections, compute {r.compute_ms:.0f} ms, "
                      f"bundle {r.bundle_id}, request {r.request_id}", file=sys.stderr)
    except grpc.RpcError as e:
        rid = dict(e.trailing_metadata() or ()).get("x-request-id")
        print(f"{e.code().name}: {e.details()}" + (f" (request {rid})" if rid else ""), file=sys.stderr)
        return 1
    except (StubsNotFoundError, OSError, ValueError) as e:
        print(f"scenepose_client: {e}" if not isinstance(e, StubsNotFoundError) else str(e), file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
