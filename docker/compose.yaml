# Two scenepose-server replicas behind Debian's nginx (gRPC, round-robin per call), and a load
# client that measures them through it. From the repository root:
#
#   docker compose -f docker/compose.yaml up --build --abort-on-container-exit --exit-code-from load
#   docker compose -f docker/compose.yaml run --rm load          # another load run
#   docker compose -f docker/compose.yaml run --rm --entrypoint cat load /data/load.json
#   docker compose -f docker/compose.yaml down -v
#
# The load client's report (stdout and /data/load.json in the `dataset` volume) has
# `served_by`: OK answers per bundle id. Both replicas serve the baked-in demo bundle, so it
# says {"demo": N}; give each replica its own bundle (volumes: ["/path/a:/models:ro"]) to see
# the split, or read nginx's access log (`docker compose logs nginx`: upstream=ADDRESS per call).
# nginx also listens on 127.0.0.1:8080 of the host:
#   build/bin/scenepose-client --server 127.0.0.1:8080 health
#
# Each replica runs one worker with one data-parallel thread (--threads-per-worker 1): on a
# 2-core host the two replicas then use a core each, as one `--workers 2` server would.
# The load is a closed loop of 4 callers for 30 s after 2 s of warm-up; change `command:`
# (scenepose-client load --help) for a sweep (--sweep 1,2,4,8) or an open loop (--rate R).

name: scenepose

x-scenepose-image: &scenepose-image
  image: scenepose:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
    target: runtime

x-scenepose-server: &scenepose-server
  <<: *scenepose-image
  command: ["--workers", "1", "--threads-per-worker", "1", "--queue", "8", "--request-memory-mb", "768",
            "--log-level", "info"]
  mem_limit: 1280m  # 1 worker x --request-memory-mb 768 + 512 MiB for the bundle and the process
  # The image's HEALTHCHECK: scenepose-client health on 127.0.0.1:50051 inside the container.
  restart: unless-stopped
  stop_grace_period: 40s  # SIGTERM drains in-flight calls for up to --drain-seconds (30)

services:
  scenepose-1:
    <<: *scenepose-server

  scenepose-2:
    <<: *scenepose-server

  nginx:
    image: scenepose-nginx:latest
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: nginx
    volumes:
      - ./nginx.conf:/etc/nginx/scenepose.conf:ro
    ports:
      - "127.0.0.1:8080:8080"
    # nginx resolves the upstream names once, at start-up: start it when both replicas answer.
    # Its master runs as root (the access log goes to /dev/stdout), the worker as nobody.
    depends_on:
      scenepose-1:
        condition: service_healthy
      scenepose-2:
        condition: service_healthy
    restart: unless-stopped

  # One-shot: procedural objects and a small cluttered dataset in the `dataset` volume
  # (kept across runs: made again only when missing).
  dataset:
    <<: *scenepose-image
    entrypoint: ["/bin/sh", "-ec"]
    command:
      - |
        if [ ! -f /data/dataset/.complete ]; then
          rm -rf /data/objects /data/dataset
          scenepose-synth --log-level warn objects --set demo --out /data/objects
          scenepose-synth --log-level warn scenes --objects /data/objects --out /data/dataset \
            --preset table --scenes 4 --frames 3 --seed 2026
          touch /data/dataset/.complete
        fi
        echo "dataset: $$(ls /data/dataset)"
    volumes:
      - dataset:/data
    healthcheck:
      disable: true
    restart: "no"

  load:
    <<: *scenepose-image
    entrypoint: ["scenepose-client"]
    command: ["--server", "nginx:8080", "--deadline-ms", "60000",
              "load", "--dataset", "/data/dataset", "--concurrency", "4",
              "--duration", "30", "--warmup", "2", "--json", "/data/load.json"]
    volumes:
      - dataset:/data
    depends_on:
      nginx:
        condition: service_started
      dataset:
        condition: service_completed_successfully
    healthcheck:
      disable: true
    restart: "no"

volumes:
  dataset:
