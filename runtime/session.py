"""Zenoh sessions and their configs: the one place covtrack builds a ``zenoh.Config``.

Every simulation process is a Zenoh *client* connected to one router (``runtime.router``): in
Zenoh 1.10 two peers that only connect to a router are not routed to each other.  Multicast and
gossip scouting are off and endpoints are explicit; ``connect/timeout_ms`` makes a client retry
until the router is up, so start order does not matter, and fail with a clear error after it.
Defaults (endpoint, connect timeout, lease) come from ``common.defaults``.

A Zenoh JSON5 config file (``--zenoh-config``) adds only its TLS, authentication and lease
sections (:data:`ZENOH_FILE_KEYS`) to these configs: mode, endpoints and scouting stay
covtrack's, set from its own flags (docs/deployment.md, "TLS and user/password authentication").
"""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from covtrack.common.defaults import CONNECT_TIMEOUT_MS, LEASE_MS, LOCAL_ENDPOINT

# Zenoh's default retry (1 s, doubling up to 4 s) leaves a client started before its router
# idle for seconds after the router came up; a connect attempt on loopback costs nothing.
RETRY = {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 1.5}

# The sections of a Zenoh config file that covtrack takes over.
ZENOH_FILE_KEYS = (
    "transport/link/tls",
    "transport/auth/usrpwd",
    "transport/auth/pubkey",
    "transport/link/tx/lease",
    "transport/link/tx/keep_alive",
)


def _endpoints(endpoints: list[str], what: str) -> str:
    if (
        isinstance(endpoints, str)
        or not endpoints
        or not all(isinstance(e, str) and e for e in endpoints)
    ):
        raise ValueError(
            f"{what}: expected a non-empty list of endpoints such as [{LOCAL_ENDPOINT!r}], "
            f"got {endpoints!r}"
        )
    return json.dumps(list(endpoints))


def _positive_ms(value: int, what: str) -> str:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ValueError(f"{what}: expected an int > 0, got {value!r}")
    return json.dumps(value)


def _base_config(mode: str) -> zenoh.Config:
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "false")
    return config


def client_config(
    connect: list[str],
    *,
    timeout_ms: int = CONNECT_TIMEOUT_MS,
    lease_ms: int | None = None,
) -> zenoh.Config:
    """Client-mode config connected to ``connect`` (the router), retrying for ``timeout_ms``.

    ``lease_ms`` (Zenoh's ``transport/link/tx/lease``, 10 s by default) bounds how long a hung,
    not crashed, process stays alive for the others; a killed one is seen at once.
    """
    config = _base_config("client")
    config.insert_json5("connect/endpoints", _endpoints(connect, "connect"))
    config.insert_json5("connect/timeout_ms", _positive_ms(timeout_ms, "timeout_ms"))
    config.insert_json5("connect/retry", json.dumps(RETRY))
    if lease_ms is not None:
        config.insert_json5("transport/link/tx/lease", _positive_ms(lease_ms, "lease_ms"))
    return config


def router_config(listen: list[str], lease_ms: int = LEASE_MS) -> zenoh.Config:
    """Router-mode config listening on ``listen`` (e.g. ``[LOCAL_ENDPOINT]``).

    ``lease_ms``: clients cut off from the router notice it after about this long (Zenoh's
    default is 10 s).
    """
    config = _base_config("router")
    config.insert_json5("listen/endpoints", _endpoints(listen, "listen"))
    config.insert_json5("scouting/delay", "0")  # else open() idles 500 ms with nothing to scout
    config.insert_json5("transport/link/tx/lease", _positive_ms(lease_ms, "lease_ms"))
    return config


def apply_zenoh_config_file(config: zenoh.Config, path: str | Path | None,
                            keys: tuple[str, ...] = ZENOH_FILE_KEYS) -> zenoh.Config:
    """Copy ``keys`` (TLS, user/password, lease) of the JSON5 Zenoh config ``path`` onto
    ``config``; returns ``config`` (unchanged if ``path`` is None).

    Only the keys the file changes from Zenoh's defaults are copied. Raises ValueError if the
    file cannot be read or is not a valid Zenoh config.
    """
    if path is None:
        return config
    try:
        loaded = zenoh.Config.from_file(str(path))
    except zenoh.ZError as exc:
        raise ValueError(f"{path}: not a readable Zenoh config file: {exc}") from None
    default = zenoh.Config()
    for key in keys:
        value = loaded.get_json(key)
        if value != default.get_json(key):
            config.insert_json5(key, value)
    return config


def open_session(config: zenoh.Config) -> zenoh.Session:
    """``zenoh.open(config)``, with ConnectionError naming the endpoints if it fails.

    Use it as ``with open_session(config) as session:`` (a session must be closed).
    """
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        mode = json.loads(config.get_json("mode"))
        where = config.get_json("connect/endpoints" if mode == "client" else "listen/endpoints")
        hint = " (is the router running? covtrack router -l ENDPOINT)"
        raise ConnectionError(
            f"cannot open a Zenoh {mode} session on {where}"
            f"{hint if mode == 'client' else ''}: {exc}"
        ) from exc
