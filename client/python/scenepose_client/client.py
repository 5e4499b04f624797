"""A small synchronous client of scenepose-server (Perception, Admin, grpc.health.v1).

Every call carries a deadline. Unary calls that fail with UNAVAILABLE (no server listening,
bundle not loaded yet, server draining: the request never ran) are tried again with
exponential backoff; every other status is raised at once as the grpc.RpcError it is.
"""
import time

try:
    import grpc
except ImportError as e:
    raise ImportError("scenepose_client needs grpcio: run it with Debian's /usr/bin/python3 "
                      "(packages python3-grpcio and python3-protobuf)") from e

from . import _stubs

_HEALTH_CHECK = "/grpc.health.v1.Health/Check"
# grpc.health.v1.HealthCheckResponse.ServingStatus names by value.
_SERVING_STATUS = {0: "UNKNOWN", 1: "SERVING", 2: "NOT_SERVING", 3: "SERVICE_UNKNOWN"}


def _read(value):
    """Bytes as they are; anything else is a file path whose bytes are returned."""
    if value is None or isinstance(value, bytes):
        return value
    with open(value, "rb") as f:
        return f.read()


def _encode_health_request(service):
    # HealthCheckRequest { string service = 1; } encoded by hand: Debian ships no Python health
    # stubs, and generated ones would shadow grpcio's own grpc.health package.
    data = service.encode()
    if not data:
        return b""
    n, length = len(data), b""
    while True:
        length += bytes([(n & 0x7F) | (0x80 if n > 0x7F else 0)])
        n >>= 7
        if not n:
            break
    return b"\x0a" + length + data


def _decode_health_response(data):
    # HealthCheckResponse { ServingStatus status = 1; }: a varint field 1, unknown fields skipped.
    status, i = 0, 0

    def varint():
        nonlocal i
        value, shift = 0, 0
        while True:
            b = data[i]
            i += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if b < 0x80:
                return value

    while i < len(data):
        key = varint()
        if key & 7 == 0:
            value = varint()
            if key >> 3 == 1:
                status = value
        elif key & 7 == 2:
            i += varint()
        else:
            raise ValueError(f"unexpected wire type {key & 7} in HealthCheckResponse")
    return _SERVING_STATUS.get(status, str(status))


class Client:
    """Connection to one scenepose-server (any gRPC target: HOST:PORT, dns:///NAME:PORT, ...).

    Args:
      target: gRPC target, e.g. "127.0.0.1:50051".
      deadline_s: deadline of each unary attempt, seconds (> 0).
      retries: most attempts of a unary call in total when the answer is UNAVAILABLE (1 = no
        retry). reload_bundle and stream are attempted once.
      backoff_s: sleep after the first UNAVAILABLE, seconds; doubled after each further one.
      max_backoff_s: upper bound of one sleep, seconds.
      token: bearer token, sent as "authorization: Bearer TOKEN" on every call.
      admin_token: token for the Admin service when the server has a separate one
        (scenepose-server --admin-token-file); default: `token`.
      metadata: extra (key, value) pairs (or a dict) sent on every call; keys lower case.
      request_id: sent as "x-request-id" (printable, at most 128 characters); the server echoes
        it in EstimateResponse.request_id and its logs. None: the server makes one up per call.
      tls_ca: PEM root certificate(s) (bytes or a file path). Any of tls_ca / tls_cert /
        tls_key turns TLS on (grpc.ssl_channel_credentials; tls_ca None = system roots).
      tls_cert, tls_key: PEM client certificate chain and private key for mutual TLS.
      tls_server_name: name to check the server certificate against instead of the target's.
      max_message_mb: largest message sent or received, MiB (a raw 1280 x 720 RGB-D frame
        is 4.6 MB).
      on_retry: called as on_retry(attempt, error, sleep_s) before each backoff sleep; attempt
        is the 1-based number of the attempt that failed.
    """

    def __init__(self, target, *, deadline_s=30.0, retries=3, backoff_s=0.2, max_backoff_s=5.0,
                 token=None, admin_token=None, metadata=None, request_id=None, tls_ca=None,
                 tls_cert=None, tls_key=None, tls_server_name=None, max_message_mb=64,
                 on_retry=None):
        if deadline_s <= 0:
            raise ValueError(f"deadline_s must be > 0, got {deadline_s}")
        if retries < 1:
            raise ValueError(f"retries (attempts in total) must be >= 1, got {retries}")
        if backoff_s < 0 or max_backoff_s < backoff_s:
            raise ValueError(f"need 0 <= backoff_s <= max_backoff_s, got {backoff_s}, {max_backoff_s}")
        self._pb, self._pb_grpc = _stubs.load()
        self.target = target
        self.deadline_s = deadline_s
        self.retries = retries
        self.backoff_s = backoff_s
        self.max_backoff_s = max_backoff_s
        self.request_id = request_id
        self.on_retry = on_retry
        extra = list(metadata.items() if isinstance(metadata, dict) else metadata or [])
        self._metadata = extra + ([("authorization", "Bearer " + token)] if token else [])
        admin = admin_token or token
        self._admin_metadata = extra + ([("authorization", "Bearer " + admin)] if admin else [])
        options = [
            ("grpc.max_send_message_length", max_message_mb << 20),
            ("grpc.max_receive_message_length", max_message_mb << 20),
            # Reconnect on the retry schedule rather than gRPC's default 1 s .. 120 s (x 1.6
            # per failure), so a retry after a restart finds the new server.
            ("grpc.initial_reconnect_backoff_ms", max(int(backoff_s * 1000), 50)),
            ("grpc.max_reconnect_backoff_ms", max(int(max_backoff_s * 1000), 50)),
        ]
        if tls_server_name:
            options.append(("grpc.ssl_target_name_override", tls_server_name))
        if tls_ca is not None or tls_cert is not None or tls_key is not None:
            creds = grpc.ssl_channel_credentials(root_certificates=_read(tls_ca),
                                                 private_key=_read(tls_key),
                                                 certificate_chain=_read(tls_cert))
            self._channel = grpc.secure_channel(target, creds, options=options)
        else:
            self._channel = grpc.insecure_channel(target, options=options)
        self._perception = self._pb_grpc.PerceptionStub(self._channel)
        self._health = self._channel.unary_unary(_HEALTH_CHECK,
                                                 request_serializer=_encode_health_request,
                                                 response_deserializer=_decode_health_response)

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call_metadata(self, request_id, admin=False):
        md = list(self._admin_metadata if admin else self._metadata)
        request_id = request_id if request_id is not None else self.request_id
        if request_id:
            md.append(("x-request-id", request_id))
        return md

    def _unary(self, method, request, *, timeout_s=None, request_id=None, attempts=None,
               admin=False):
        attempts = attempts or self.retries
        metadata = self._call_metadata(request_id, admin)
        for attempt in range(1, attempts + 1):
            try:
                return method(request, timeout=timeout_s or self.deadline_s, metadata=metadata)
            except grpc.RpcError as e:
                if e.code() != grpc.StatusCode.UNAVAILABLE or attempt == attempts:
                    raise
                sleep_s = min(self.backoff_s * 2 ** (attempt - 1), self.max_backoff_s)
                if self.on_retry:
                    self.on_retry(attempt, e, sleep_s)
                self._backoff(sleep_s)

    def _backoff(self, sleep_s):
        # A grpcio channel whose connection failed reconnects only while a call waits on it
        # (else about every 5 s), so a plain sleep would retry into the old failure after a
        # server restart. A health call with wait_for_ready spends the sleep waiting for the
        # connection; it ending early does not shorten the sleep, as UNAVAILABLE also means
        # "bundle not loaded yet" on a connected channel.
        end = time.monotonic() + sleep_s
        if sleep_s > 0:
            try:
                self._health("", timeout=sleep_s, wait_for_ready=True, metadata=self._metadata)
            except grpc.RpcError:
                pass
        time.sleep(max(0.0, end - time.monotonic()))

    def health(self, service=""):
        """grpc.health.v1 Check: "SERVING", "NOT_SERVING" (bundle not loaded yet), "UNKNOWN" or
        "SERVICE_UNKNOWN". service "" is the server as a whole, or "scenepose.v1.Perception"."""
        return self._unary(self._health, service)

    def wait_until_serving(self, timeout_s=30.0, service=""):
        """Polls health() until SERVING; raises TimeoutError after timeout_s seconds."""
        end = time.monotonic() + timeout_s
        while True:
            try:
                status = self._unary(self._health, service, attempts=1,
                                     timeout_s=max(min(self.deadline_s, end - time.monotonic()), 0.1))
                if status == "SERVING":
                    return
            except grpc.RpcError as e:
                if e.code() not in (grpc.StatusCode.UNAVAILABLE, grpc.StatusCode.DEADLINE_EXCEEDED):
                    raise
                status = e.code().name
            if time.monotonic() >= end:
                raise TimeoutError(f"{self.target} not SERVING after {timeout_s} s (last: {status})")
            time.sleep(0.1)

    def list_objects(self):
        """ListObjectsResponse: bundle_id and the objects (id, name, diameter_m, extent_m)."""
        return self._unary(self._perception.ListObjects, self._pb.ListObjectsRequest())

    def server_info(self):
        """ServerInfo: bundle, pipelines, recognizers, workers, queue, bundle_generation."""
        return self._unary(self._perception.GetServerInfo, self._pb.GetServerInfoRequest())

    def estimate(self, request, *, timeout_s=None, request_id=None):
        """Estimate one EstimateRequest (see bop.frame_request); returns the EstimateResponse
        (detections highest score first, poses object-to-camera, translations in metres).
        Raises grpc.RpcError: INVALID_ARGUMENT for a malformed frame, RESOURCE_EXHAUSTED when
        the server's queue is full, UNAVAILABLE after `retries` attempts, ..."""
        return self._unary(self._perception.Estimate, request, timeout_s=timeout_s,
                           request_id=request_id)

    def stream(self, requests, *, timeout_s=3600.0, request_id=None):
        """StreamEstimate: sends the EstimateRequests of an iterable (read lazily, so it can be
        a live camera) and yields one EstimateResponse per request, in order. A frame's own
        failure does not end the stream: check response.frame_status (FRAME_STATUS_ERROR with
        error_code / error_message, FRAME_STATUS_SKIPPED for newest_only frames replaced by a
        newer one). timeout_s bounds the whole stream, seconds (default one hour). Not retried;
        a failure of the stream itself raises grpc.RpcError (UNIMPLEMENTED from servers without
        it). Closing the generator early cancels the call."""
        _stubs.require(self._perception, "StreamEstimate", "StreamEstimate")
        call = self._perception.StreamEstimate(iter(requests), timeout=timeout_s,
                                               metadata=self._call_metadata(request_id))
        try:
            yield from call
        finally:
            call.cancel()  # no-op once the stream has ended

    def reload_bundle(self, models_dir="", *, timeout_s=None):
        """Admin.ReloadBundle: loads the server's bundle folder again (or models_dir) and swaps
        it in between requests. Returns ReloadBundleResponse (bundle_id, bundle_generation,
        load_ms in milliseconds). A bundle that does not load raises grpc.RpcError and the old
        one keeps serving. Attempted once; timeout_s default max(deadline_s, 120) seconds, as
        loading a bundle can take longer than a frame."""
        _stubs.require(self._pb_grpc, "AdminStub", "the Admin service")
        admin = self._pb_grpc.AdminStub(self._channel)
        return self._unary(admin.ReloadBundle, self._pb.ReloadBundleRequest(models_dir=models_dir),
                           timeout_s=timeout_s or max(self.deadline_s, 120.0), attempts=1,
                           admin=True)
