# syntax=docker/dockerfile:1
# scenepose in a container: Debian 12 (bookworm) throughout, the same packages as a developer's
# machine (scripts/install-deps.sh), the release preset, and the demo bundle baked in at /models.
#
#   docker build -f docker/Dockerfile -t scenepose .                 # from the repository root
#   docker run --rm -p 127.0.0.1:50051:50051 scenepose --workers 2   # extra args go to the server
#   docker run --rm -p 127.0.0.1:50051:50051 -v /path/to/bundle:/models:ro scenepose
#                                       # serve another bundle (a folder holding manifest.json)
#   docker run --rm -v "$PWD/out:/out" --entrypoint scenepose-train scenepose \
#       --pipeline baseline --objects procedural:demo --out /out/bundle    # the tools are in it too
#
# Stages: `build` (compiler, -dev packages, the build tree), `nginx` (Debian's nginx for
# docker/compose.yaml) and `runtime` (the default, last: bookworm-slim with only the shared
# libraries the binaries link). scripts/test-container.sh builds and checks it with podman.
# The server listens on 0.0.0.0:50051 in plaintext: publish it on loopback or keep it on a
# private network. Port 9464 is reserved for Prometheus metrics (--metrics-listen 0.0.0.0:9464).

ARG BUILD_IMAGE=debian:bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

# --- build --------------------------------------------------------------------------------------
FROM ${BUILD_IMAGE} AS build
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
# The package step first, so that a source change does not reinstall the toolchain.
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN bash scripts/install-deps.sh && rm -rf /var/lib/apt/lists/*
COPY . .
# Without .git (see .dockerignore) CMake's `git describe` finds nothing and the version says
# "0.1.0+unknown". Tests are off: they need GTest / Google Benchmark and are run outside.
# ccache (installed by install-deps.sh) keeps its cache in a build cache mount, so a rebuild
# after a small source change recompiles only what changed. JOBS empty = Ninja's default.
ARG JOBS=
ENV CCACHE_DIR=/ccache
RUN --mount=type=cache,target=/ccache,id=scenepose-ccache \
    cmake --preset release -DSCENEPOSE_BUILD_TESTS=OFF \
 && cmake --build --preset release ${JOBS:+-j ${JOBS}} \
      --target scenepose-server scenepose-client scenepose-synth scenepose-train \
 && { ccache --show-stats || true; }
# The demo bundle, made the way scripts/demo.sh makes models/demo.
RUN build/bin/scenepose-synth --log-level warn objects --set demo --out /tmp/objects \
 && build/bin/scenepose-train --log-level warn --pipeline baseline --objects /tmp/objects \
      --out /out/models --bundle-id demo \
 && rm -rf /tmp/objects

# --- nginx (docker/compose.yaml's gRPC load balancer) -------------------------------------------
# Debian's nginx-light (grpc_pass and HTTP/2 are built in). The configuration is mounted from
# docker/nginx.conf; nginx runs with the prefix /var/lib/nginx/scenepose for its pid file and
# temporary folders, and listens on 8080.
FROM ${RUNTIME_IMAGE} AS nginx
RUN apt-get update \
 && apt-get install -y --no-install-recommends nginx-light \
 && rm -rf /var/lib/apt/lists/* \
 && install -d /var/lib/nginx/scenepose
EXPOSE 8080
STOPSIGNAL SIGQUIT
ENTRYPOINT ["/usr/sbin/nginx", "-p", "/var/lib/nginx/scenepose/", "-e", "stderr", "-c", "/etc/nginx/scenepose.conf", "-g", "daemon off;"]

# --- runtime (the default target) ---------------------------------------------------------------
FROM ${RUNTIME_IMAGE} AS runtime
# The packages that own the libraries the four binaries link (readelf -d NEEDED, dpkg -S);
# apt brings their own dependencies (VTK through PCL's io, GDAL through OpenCV's imgcodecs).
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      libabsl20220623 libprotobuf32 libgrpc29 libgrpc++1.51 \
      libpcl-common1.13 libpcl-features1.13 libpcl-io1.13 libpcl-kdtree1.13 \
      libpcl-recognition1.13 libpcl-search1.13 \
      libopencv-core406 libopencv-imgproc406 libopencv-imgcodecs406 \
      libopencv-features2d406 libopencv-flann406 \
      libprometheus-cpp-core1.0 libprometheus-cpp-pull1.0 \
      libsvm3 liblinear4 liblzf1 libassimp5 libspdlog1.10 libfmt9 libgomp1 libstdc++6 \
      libcpp-httplib0.11 \
 && rm -rf /var/lib/apt/lists/* \
 && groupadd --system --gid 10001 scenepose \
 && useradd --system --uid 10001 --gid 10001 --home-dir /nonexistent --no-create-home \
      --shell /usr/sbin/nologin scenepose \
 && install -d -o 10001 -g 10001 /data
COPY --from=build /src/build/bin/scenepose-server /src/build/bin/scenepose-client \
                  /src/build/bin/scenepose-synth /src/build/bin/scenepose-train /usr/local/bin/
# A library added to the build but not to the list above fails here, not at run time.
RUN if ldd /usr/local/bin/scenepose-* | grep "not found"; then exit 1; fi
# Baked-in demo bundle; mount another over it with -v /path/to/bundle:/models:ro.
COPY --from=build /out/models /models
# The server writes nothing but its log (stderr); /data (owned by the user) is for datasets
# and reports of the tools, e.g. a named volume in docker/compose.yaml.
USER 10001:10001
WORKDIR /data
EXPOSE 50051 9464
# grpc.health.v1 Check of the whole server: SERVING once the bundle is loaded. It assumes the
# default port; a container started with another --listen needs --health-cmd to match.
HEALTHCHECK --interval=10s --timeout=5s --start-period=60s --retries=3 \
  CMD ["scenepose-client", "--server", "127.0.0.1:50051", "--deadline-ms", "3000", "health"]
# Admin.ReloadBundle loads only folders under /models (the default, the parent of --models,
# would be the container's whole file system).
ENTRYPOINT ["scenepose-server", "--models", "/models", "--models-root", "/models", \
            "--listen", "0.0.0.0:50051"]
CMD []
