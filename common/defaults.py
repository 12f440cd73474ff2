"""Default endpoints and timeouts, defined once for every process, the CLI and the compose file.

Units are in the names.  Where a default is overridden (a flag, a scenario key), the override is
documented beside the flag; nothing else spells these numbers.
"""

ZENOH_PORT = 7447
LOCAL_ENDPOINT = f"tcp/127.0.0.1:{ZENOH_PORT}"  # the router of a local run, and the CLI default
# A client keeps retrying its router this long before giving up: long enough for a router on
# another host (or in a container that starts later) to come up, short enough to fail clearly.
CONNECT_TIMEOUT_MS = 30_000
# Zenoh lease of every link (Zenoh's own default is 10 s): a hung, not crashed, process is seen
# gone after about this long.  The scenario's faults.lease_ms and --lease-ms override it.
LEASE_MS = 1000
