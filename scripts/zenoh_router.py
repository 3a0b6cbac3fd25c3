"""The router behind scripts/zenoh-router (see there)."""

import argparse
import os
import signal
import sys
import threading

import zenoh

DEFAULT_LISTEN = "tcp/localhost:7447"


def config(path, listen):
    path = path or os.environ.get("ZENOH_ROUTER_CONFIG_URI", "").strip()
    if path:
        try:
            conf = zenoh.Config.from_file(path)
        except Exception as e:  # zenoh raises its own error type
            sys.exit(f"zenoh-router: cannot load {path}: {e}")
    else:
        conf = zenoh.Config()
        conf.insert_json5("listen/endpoints", f'["{DEFAULT_LISTEN}"]')
        conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("mode", '"router"')
    for entry in filter(None, (e.strip() for e in os.environ.get("ZENOH_CONFIG_OVERRIDE", "").split(";"))):
        key, sep, value = entry.partition("=")
        if not sep:
            sys.exit(f"zenoh-router: ZENOH_CONFIG_OVERRIDE: {entry!r} is not key=value")
        try:
            conf.insert_json5(key.strip(), value.strip())
        except Exception as e:
            sys.exit(f"zenoh-router: ZENOH_CONFIG_OVERRIDE: {key.strip()}: {e}")
    if listen:
        conf.insert_json5("listen/endpoints", f'["{listen}"]')
    return conf


def main():
    parser = argparse.ArgumentParser(prog="zenoh-router", description="A Zenoh router for rmw_zenoh peers.")
    parser.add_argument("--config", help="JSON5 router config (default: ZENOH_ROUTER_CONFIG_URI)")
    parser.add_argument("--listen", help=f"endpoint to listen on (default {DEFAULT_LISTEN})")
    args = parser.parse_args()
    # RUST_LOG as for any zenoh process (`RUST_LOG=zenoh::net::routing::interceptor=debug`
    # shows each message the access control refuses).
    zenoh.try_init_log_from_env()
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        session = zenoh.open(config(args.config, args.listen))
    except Exception as e:
        sys.exit(f"zenoh-router: cannot start: {e}")
    endpoints = session.config.get_json("listen/endpoints") if hasattr(session, "config") else ""
    print(f"zenoh-router: {session.zid()} listening on {endpoints or args.listen or DEFAULT_LISTEN}", flush=True)
    stop.wait()
    session.close()


if __name__ == "__main__":
    main()
