#!/usr/bin/env python3
"""The dependency arrows of ../shared/DESIGN.md, checked on the sources' #include lines.

Inside lib/, a folder may include only the folders listed for it below (and itself); a
pipeline folder (lib/pipelines/NAME) may include another pipeline only when listed. Outside
lib/: the client includes no server header, and nothing in lib/ includes generated protobuf
or gRPC code; no registration name a pipeline declares is written outside lib/pipelines. Given
the client binary: it defines no server or pipeline symbol and links no
PCL, VTK or Boost library. Prints each violation as FILE:LINE: FOLDER -> FOLDER and exits 1 when any."""
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parents[2])
CLIENT_BIN = sys.argv[2] if len(sys.argv) > 2 else None
# Code a client binary must not carry: the pipelines, the bundle, the server.
SERVER_SYMBOLS = re.compile(r"scenepose::(Pipeline::|PipelineKind|ModelBundle::|ObjRecRansac|OrrBackend|"
                            r"PerceptionService|ServerRunner|RequestFromProto|ResultToProto|TrainBundle)")
BASE = {"core"}
ALLOWED = {
    "core": set(),
    "geometry": {"core"},
    "render": {"core"},
    "io": {"core", "geometry"},
    "features": {"core", "geometry"},
    "pooling": {"core", "geometry", "features"},
    "registration": {"core", "geometry"},
    "segmentation": {"core", "geometry", "features", "pooling"},
    "textured": {"core", "geometry", "io"},
    "verification": {"core", "geometry", "render"},
    "eval": {"core", "geometry", "io", "render"},
    "synth": {"core", "geometry", "io", "render"},
    "model": {"core", "geometry", "io", "render", "verification"},
}
BELOW_PIPELINE = set(ALLOWED) - {"model"}
ALLOWED["pipeline"] = BELOW_PIPELINE | {"model"}
ALLOWED["pipelines"] = ALLOWED["pipeline"] | {"pipeline"}
ALLOWED["workflow"] = ALLOWED["pipelines"] | {"pipelines", "eval", "synth"}
# lib/pipelines/NAME -> the folders of lib/pipelines it includes: orr, the module the
# ObjRecRANSAC pipelines share (settings, recognisers, round strategies), is no pipeline.
PIPELINE_DEPS = {"baseline": {"orr"}, "midlevel": {"orr"}, "hierarchical": {"orr"}}

# Folders of lib/pipelines that are shared by pipelines, not pipelines of their own.
SHARED_PIPELINE_MODULES = {"orr"}
# Where a pipeline may be named outside its folder, and the product trees searched for it.
PIPELINE_TOUCHES = {"lib/pipelines/registry.cc", "lib/CMakeLists.txt"}
PRODUCT_TREES = ["lib", "server", "client", "proto", "tools", "docker", "CMakeLists.txt"]
PRODUCT_SUFFIXES = {".cc", ".h", ".txt", ".proto", ".py", ".sh", ".cmake", ""}

INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')
# A pipeline's vocabulary is its plug-in's (PipelineKind::registrations()): the names it
# declares appear as string literals nowhere outside lib/pipelines, so a new pipeline brings
# its names in its own folder and the client takes them from GetServerInfo.
DECLARED = re.compile(r"[Rr]egistrations\(\)[^{;]*\{\s*return\s*\{([^}]*)\}")
VOCABULARY_FREE = ["client", "server", "proto/wire", "tools", "lib/pipeline", "lib/workflow"]


def sources(folder):
    return sorted(p for p in folder.rglob("*") if p.suffix in {".h", ".cc"})


def main():
    bad = []
    lib = ROOT / "lib"
    for path in sources(lib):
        rel = path.relative_to(lib).parts
        top = rel[0]
        if top not in ALLOWED:
            bad.append(f"{path}: folder lib/{top} has no entry in tests/layers/check_layers.py")
            continue
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            m = INCLUDE.match(line)
            if not m:
                continue
            inc = m.group(1)
            if inc.endswith(".pb.h") or inc.startswith("grpc"):
                bad.append(f"{path}:{n}: lib includes generated wire code {inc}")
                continue
            parts = inc.split("/")
            if len(parts) < 2 or parts[0] == "absl":
                continue
            dep = parts[0]
            if dep == top:
                if top == "pipelines" and len(rel) > 2 and len(parts) > 2 and parts[1] != rel[1]:
                    if parts[1] not in PIPELINE_DEPS.get(rel[1], set()):
                        bad.append(f"{path}:{n}: pipelines/{rel[1]} -> pipelines/{parts[1]} (not among its dependencies)")
                continue
            if dep not in ALLOWED[top]:
                bad.append(f"{path}:{n}: {top} -> {dep}")
    # The server's headers, and the wire module's half that speaks the pipeline library's types.
    server_only = {p.name for p in (ROOT / "server").glob("*.h")} | {"wire/pipeline_codec.h"}
    for path in sources(ROOT / "client"):
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            m = INCLUDE.match(line)
            if m and (m.group(1) in server_only or m.group(1).startswith("server/")):
                bad.append(f"{path}:{n}: client -> server header {m.group(1)}")
    names = set()
    for path in sources(lib / "pipelines"):
        for m in DECLARED.finditer(path.read_text(errors="replace")):
            names |= set(re.findall(r'"([^"]+)"', m.group(1)))
    if not names:
        bad.append("lib/pipelines: no pipeline declares registrations() (the pattern is stale?)")
    for folder in VOCABULARY_FREE:
        for path in sources(ROOT / folder):
            for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                code = line.split("//")[0]
                for lit in re.findall(r'"([^"]*)"', code):
                    if lit in names:
                        bad.append(f"{path}:{n}: registration '{lit}' outside its pipeline's plug-in")
    print(f"registrations the plug-ins declare: {', '.join(sorted(names))}; "
          f"none named in {', '.join(VOCABULARY_FREE)}")
    # The files a pipeline touches: outside its own folder, only the registry's line and its
    # CMake module name its folder (tests and benchmarks of it aside).
    for folder in sorted(p for p in (lib / "pipelines").iterdir() if p.is_dir()):
        if folder.name in SHARED_PIPELINE_MODULES:
            continue
        needle = f"pipelines/{folder.name}/"
        touched = []
        for tree in PRODUCT_TREES:
            for path in sorted((ROOT / tree).rglob("*")) if (ROOT / tree).is_dir() else [ROOT / tree]:
                if not path.is_file() or folder in path.parents or path.suffix not in PRODUCT_SUFFIXES:
                    continue
                if needle in path.read_text(errors="replace"):
                    touched.append(str(path.relative_to(ROOT)))
        for t in touched:
            if t not in PIPELINE_TOUCHES:
                bad.append(f"{t}: names {needle} (a pipeline is its folder, a registry line and a CMake module)")
        print(f"files outside {needle} that name it: {', '.join(touched) or 'none'}")
    if CLIENT_BIN:
        nm = subprocess.run(["nm", "-C", "--defined-only", CLIENT_BIN], capture_output=True, text=True, check=True)
        found = sorted({m.group(0) for m in SERVER_SYMBOLS.finditer(nm.stdout)})
        for f in found:
            bad.append(f"{CLIENT_BIN}: defines {f}")
        print(f"{CLIENT_BIN}: {len(nm.stdout.splitlines())} symbols, none of the server's or the pipelines'"
              if not found else f"{CLIENT_BIN}: carries server / pipeline code")
        # The client needs the proto, the client library, image io and eval: no PCL (nor the
        # VTK that PCL's io brings).
        dyn = subprocess.run(["readelf", "-d", CLIENT_BIN], capture_output=True, text=True, check=True)
        needed = re.findall(r"\(NEEDED\).*\[(.+?)\]", dyn.stdout)
        heavy = [lib for lib in needed if lib.startswith(("libpcl_", "libvtk", "libboost_"))]
        for lib in heavy:
            bad.append(f"{CLIENT_BIN}: links {lib}")
        print(f"{CLIENT_BIN}: {len(needed)} shared libraries, none of PCL, VTK or Boost" if not heavy
              else f"{CLIENT_BIN}: links PCL / VTK / Boost")
    for b in bad:
        print(b)
    print(f"{'FAIL' if bad else 'ok'}: {len(bad)} violation(s) of the dependency arrows and the plug-ins' vocabulary")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
