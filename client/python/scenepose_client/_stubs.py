"""Finds the Python stubs generated from proto/scenepose/v1/perception.proto.

They are build outputs, never committed: the build writes them to build/python; any other
directory made with protoc + grpc_python_plugin works too. Looked up in $SCENEPOSE_PY_STUBS
(one directory or several separated by os.pathsep, searched first), then on sys.path.
"""
import os
import sys

ENV_VAR = "SCENEPOSE_PY_STUBS"

_GENERATE = ("protoc --proto_path=proto --python_out=DIR --grpc_out=DIR "
             "--plugin=protoc-gen-grpc=$(command -v grpc_python_plugin) "
             "proto/scenepose/v1/perception.proto")


class StubsNotFoundError(ImportError):
    """The generated scenepose.v1 stubs (or grpcio / protobuf themselves) cannot be imported."""


_cache = None


def load():
    """Returns (perception_pb2, perception_pb2_grpc), importing them on first use."""
    global _cache
    if _cache is not None:
        return _cache
    dirs = [d for d in os.environ.get(ENV_VAR, "").split(os.pathsep) if d]
    for d in reversed(dirs):
        if d not in sys.path:
            sys.path.insert(0, d)
    try:
        from scenepose.v1 import perception_pb2 as pb
        from scenepose.v1 import perception_pb2_grpc as pb_grpc
    except ImportError as e:
        if e.name and e.name.split(".")[0] in ("grpc", "google"):
            raise StubsNotFoundError(
                f"scenepose_client: cannot import {e.name}: run it with Debian's /usr/bin/python3 "
                "(packages python3-grpcio and python3-protobuf)") from e
        where = f"{ENV_VAR}={os.environ[ENV_VAR]} and sys.path" if dirs else "sys.path"
        raise StubsNotFoundError(
            f"scenepose_client: generated stubs scenepose/v1/perception_pb2.py not found on {where}. "
            f"Put the build's stub directory on sys.path (PYTHONPATH=/path/to/build/python) or set "
            f"{ENV_VAR}=DIR, with DIR made by: {_GENERATE}") from e
    _cache = (pb, pb_grpc)
    return _cache


def require(obj, attribute, what):
    """Fails clearly when stubs generated from an older proto lack `attribute` (e.g. Admin)."""
    if not hasattr(obj, attribute):
        pb, _ = load()
        raise StubsNotFoundError(
            f"scenepose_client: the stubs in {os.path.dirname(pb.__file__)} predate {what}; "
            f"regenerate them from the current proto (rebuild, or: {_GENERATE})")
