"""User Zenoh configuration files (JSON5) with rtcore's defaults under them.

``load_zenoh_config(path)`` reads a Zenoh JSON5 file (the format of ``zenohd -c``), applies
rtcore's defaults for every key the file does not set (multicast scouting off, peer mode, the
real-time queue size), then ``overrides`` (keys rtcore must set, e.g. endpoints given in the YAML),
and returns a ``zenoh.Config``. Relative certificate and key paths under ``transport/link/tls``
are taken relative to the file's directory, so a directory of JSON5 files and certificates can
move as one. Errors name the file, the key and the reason (``ZenohConfigError``).

``RUST_LOG`` is honoured once a user file is loaded (``zenoh.try_init_log_from_env``), so the
access-control trace of Zenoh (``zenoh::net::routing::interceptor::access_control=trace``:
"... CertCommonName(viewer) ... is unauthorized to Put (ingress) on rtcore/<robot>/cmd") reaches
the daemon's stderr.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

# rtcore's defaults, applied only where the file says nothing ("a/b/c" = nested keys)
RTCORE_DEFAULTS: dict[str, Any] = {
    "mode": "peer",
    "scouting/multicast/enabled": False,
    "transport/link/tx/queue/size/real_time": 16,
}
TLS_PATH_KEYS = ("root_ca_certificate", "listen_private_key", "listen_certificate", "connect_private_key",
                 "connect_certificate")

ENDPOINT_KEYS = ("listen/endpoints", "connect/endpoints")
TLS_PROTOCOLS = ("tls/", "quic/")  # the link protocols that use transport/link/tls

_log_started = False


def uses_tls(doc: dict) -> bool:
    """True when a Zenoh config document secures its links with TLS: its own endpoints are tls/ (or
    quic/), or it names a certificate to present or mutual TLS."""
    for key in ENDPOINT_KEYS:
        node: Any = doc
        for part in key.split("/"):
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, list) and any(str(ep).startswith(TLS_PROTOCOLS) for ep in node):
            return True
    tls = doc.get("transport", {}).get("link", {}).get("tls") if isinstance(doc.get("transport"), dict) else None
    return isinstance(tls, dict) and bool(tls.get("listen_certificate") or tls.get("connect_certificate")
                                          or tls.get("enable_mtls"))


class ZenohConfigError(ValueError):
    def __init__(self, path: str | Path, key: str, reason: str):
        self.path, self.key, self.reason = str(path), key, reason
        super().__init__(f"{path}: {key or '<file>'}: {reason}")


def read_json5(path: str | Path) -> dict:
    """The file as a dict; ZenohConfigError if it cannot be read or is not a JSON5 object."""
    import json5

    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ZenohConfigError(path, "", f"cannot read: {exc.strerror or exc}") from exc
    try:
        doc = json5.loads(text)
    except ValueError as exc:
        raise ZenohConfigError(path, "", f"not valid JSON5: {exc}") from exc
    if not isinstance(doc, dict):
        raise ZenohConfigError(path, "", "expected a JSON5 object at the top level")
    return doc


def has_key(doc: dict, key: str) -> bool:
    node: Any = doc
    for part in key.split("/"):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def set_key(doc: dict, key: str, value: Any) -> None:
    parts = key.split("/")
    node = doc
    for part in parts[:-1]:
        nxt = node.get(part)
        if not isinstance(nxt, dict):
            nxt = node[part] = {}
        node = nxt
    node[parts[-1]] = value


def resolve_tls_paths(doc: dict, base: Path) -> None:
    tls = doc.get("transport", {}).get("link", {}).get("tls") if isinstance(doc.get("transport"), dict) else None
    if not isinstance(tls, dict):
        return
    for k in TLS_PATH_KEYS:
        v = tls.get(k)
        if isinstance(v, str) and v and not Path(v).is_absolute():
            tls[k] = str((base / v).resolve())


def zenoh_config_dict(path: str | Path, defaults: dict[str, Any] | None = None,
                      overrides: dict[str, Any] | None = None) -> dict:
    """The merged document: the file, rtcore's defaults where it is silent, then ``overrides``."""
    path = Path(path)
    doc = read_json5(path)
    resolve_tls_paths(doc, path.parent)
    for k, v in (RTCORE_DEFAULTS if defaults is None else defaults).items():
        if not has_key(doc, k):
            set_key(doc, k, v)
    secured = uses_tls(doc)
    for k, v in (overrides or {}).items():
        if secured and k in ENDPOINT_KEYS:
            for ep in v or ():
                if not str(ep).startswith(TLS_PROTOCOLS):
                    raise ZenohConfigError(path, k, f"{ep!r} (from the YAML or --listen/--connect) is not a TLS "
                                                    "endpoint, and this file secures its links with TLS: it would "
                                                    "open a plain link beside or instead of them; give "
                                                    "tls/HOST:PORT endpoints")
        set_key(doc, k, v)
    tls = doc.get("transport", {}).get("link", {}).get("tls", {})
    for k in TLS_PATH_KEYS:
        v = tls.get(k) if isinstance(tls, dict) else None
        if isinstance(v, str) and not Path(v).is_file():
            raise ZenohConfigError(path, f"transport/link/tls/{k}", f"no such file {v}")
    return doc


def load_zenoh_config(path: str | Path, defaults: dict[str, Any] | None = None,
                      overrides: dict[str, Any] | None = None):
    """A ``zenoh.Config`` from a user JSON5 file with rtcore's defaults under it (see module doc)."""
    import zenoh

    global _log_started
    doc = zenoh_config_dict(path, defaults, overrides)
    try:
        cfg = zenoh.Config.from_json5(json.dumps(doc))
    except Exception as exc:  # zenoh.ZError: its message names the offending field
        raise ZenohConfigError(path, "", f"rejected by Zenoh: {exc}") from exc
    if not _log_started:
        _log_started = True
        zenoh.try_init_log_from_env()
    return cfg
