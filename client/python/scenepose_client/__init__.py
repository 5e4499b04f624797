"""Python client of scenepose-server (proto/scenepose/v1/perception.proto).

    import scenepose_client as sp
    with sp.Client("127.0.0.1:50051", token=None) as c:
        print(c.health())                                   # "SERVING"
        r = c.estimate(sp.bop.frame_request("/tmp/ds", 1, 0))
        for d in r.detections:                              # translation_m in metres
            print(d.object_name, d.score, d.translation_m.x, d.translation_m.y, d.translation_m.z)

The generated stubs are found on sys.path (the build writes them to build/python) or in
$SCENEPOSE_PY_STUBS; `scenepose_client.pb` and `.pb_grpc` are those modules (imported on first
use, so importing this package never fails for want of them).
"""
from . import bop
from ._stubs import ENV_VAR, StubsNotFoundError
from .client import Client

__all__ = ["Client", "bop", "StubsNotFoundError", "ENV_VAR", "pb", "pb_grpc"]


def __getattr__(name):
    if name in ("pb", "pb_grpc"):
        from . import _stubs
        pb, pb_grpc = _stubs.load()
        return pb if name == "pb" else pb_grpc
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
