"""The Zenoh router's access control from roles (params/security/zenoh_roles.toml), as
scripts/make-keystore writes it: default deny, and each certificate's common name gets
only the rules of its role.

What a role may do becomes rules on rmw_zenoh's key expressions, seen from the router:
`ingress` is what a client sends it, `egress` what it forwards to a client.

- publish N:   put N (ingress); hear of N's subscribers (egress declare_subscriber)
- subscribe N: declare a subscriber on N (ingress); get N's samples (egress put)
- serve S:     declare a queryable on S and reply (ingress); get S's calls (egress query)
- call S:      query S (ingress); get the replies and hear of S's servers (egress)

A topic's key is `<domain>/<namespace...>/<name>/<type>/<hash>`; transient-local topics
(`/map`, `/tf_static`, `/goal_pose`) add zenoh-ext's `<key>/@adv/{pub,sub}/...`: a
publisher's cache that late subscribers query, and tokens by which each side detects the
other. The graph's tokens (`@ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<ns>/<node>
[/<name>/<type>/<hash>/<qos>]`) are readable by every role; each role may announce only
the kinds of entity, on the names, its role has. Zenoh's access control matches a message
when a rule's key expression includes the message's: a wildcard query or subscriber is
refused unless one rule covers all of it.

    python3 scripts/zenoh_acl.py --roles params/security/zenoh_roles.toml --output router.json5 \\
        --tls CA KEY CERT --listen tls/localhost:7447 /pernav/sim_stub /pernav/learner=learner
"""

import argparse
import json
import os
import re
import sys
import tempfile
import tomllib
from pathlib import Path

FIELDS = {"description", "enclaves", "publish", "subscribe", "serve", "call"}
KINDS = ("publish", "subscribe", "serve", "call")
# A ROS name without its leading slash: tokens of letters, digits and underscores.
NAME = re.compile(r"^[A-Za-z_~][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")
ENCLAVE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")
# The liveliness token's entity kind, per role capability.
TOKEN_KIND = {"publish": "MP", "subscribe": "MS", "serve": "SS", "call": "SC"}


class RoleError(ValueError):
    """A roles file or an enclave assignment that cannot be made into rules."""


def load_roles(path):
    """The roles of `path`, checked: each error names the file, the role and the field."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise RoleError(f"{path}: cannot read: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise RoleError(f"{path}: not TOML: {e}") from None
    if not data:
        raise RoleError(f"{path}: no roles")
    roles = {}
    for name, role in data.items():
        where = f"{path}: [{name}]"
        if not isinstance(role, dict):
            raise RoleError(f"{where}: a role is a table, not {type(role).__name__}")
        if not re.fullmatch(r"[a-z][a-z0-9_]*", name):
            raise RoleError(f"{where}: a role's name is lowercase letters, digits and underscores")
        unknown = sorted(set(role) - FIELDS)
        if unknown:
            raise RoleError(f"{where}: unknown field {unknown[0]!r} (known: {', '.join(sorted(FIELDS))})")
        for field in ("enclaves", *KINDS):
            value = role.get(field, [])
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise RoleError(f"{where}.{field}: a list of strings")
        for i, enclave in enumerate(role.get("enclaves", [])):
            if not ENCLAVE.match(enclave):
                raise RoleError(f"{where}.enclaves[{i}]: {enclave!r} is not an enclave (/a/b)")
        for field in KINDS:
            for i, topic in enumerate(role.get(field, [])):
                if not (topic == "**" and field == "subscribe") and not NAME.match(topic):
                    raise RoleError(f"{where}.{field}[{i}]: {topic!r} is not a ROS name without its leading "
                                    "slash" + (" (`**` is for subscribe only)" if topic == "**" else ""))
        roles[name] = {k: list(role.get(k, [])) for k in ("enclaves", *KINDS)}
        roles[name]["description"] = str(role.get("description", ""))
    seen = {}
    for name, role in roles.items():
        for enclave in role["enclaves"]:
            if enclave in seen:
                raise RoleError(f"{path}: {enclave} is in both [{seen[enclave]}] and [{name}]")
            seen[enclave] = name
    return roles


def assign(specs, roles):
    """`ENCLAVE` or `ENCLAVE=ROLE` arguments to {enclave: role}; an enclave with no role,
    or a role the file does not have, is an error naming both."""
    out = {}
    for spec in specs:
        enclave, _, role = spec.partition("=")
        if not ENCLAVE.match(enclave):
            raise RoleError(f"enclave {enclave!r} is not an enclave (/a/b)")
        if role:
            if role not in roles:
                raise RoleError(f"{enclave}: unknown role {role!r} (roles: {', '.join(roles)})")
        else:
            role = next((name for name, r in roles.items() if enclave in r["enclaves"]), None)
            if role is None:
                raise RoleError(f"{enclave}: no role lists it; give one as {enclave}=ROLE "
                                f"(roles: {', '.join(roles)})")
        out[enclave] = role
    return out


def topic_key(name):
    """Every domain and namespace's key for topic or service `name`, of any type and hash."""
    return "**" if name == "**" else f"*/**/{name}/*/*"


def token_name(name):
    """A liveliness token's name chunk (rmw_zenoh mangles `/` to `%`), under any namespace."""
    return "$*%" + name.replace("/", "%")


def rule(role, what, messages, flow, keys):
    return {"id": f"{role}:{what}:{flow}", "messages": messages, "flows": [flow], "permission": "allow",
            "key_exprs": keys}


def role_rules(name, role):
    """The rules of one role, each message kind on exactly the keys the role needs."""
    rules = []
    pub = [topic_key(n) for n in role["publish"]]
    sub = [topic_key(n) for n in role["subscribe"]]
    serve = [topic_key(n) for n in role["serve"]]
    call = [topic_key(n) for n in role["call"]]
    adv = lambda keys, side: [f"{k}/@adv/{side}/**" for k in keys]  # noqa: E731
    # Where a client learns who else is on a key: a publisher sends only when it knows of a
    # matching subscriber, which may be declared on a wildcard (`0/**`, `ros2 topic echo`'s
    # or a recorder's). Telling a client of declarations moves no data: the graph's tokens
    # say the same to everyone.
    rules.append(rule(name, "declarations", ["declare_subscriber", "declare_queryable", "liveliness_token",
                                             "declare_liveliness_subscriber"], "egress",
                      ["**", "**/@adv/**", "@ros2_lv/**"]))
    if pub:
        # `reply` carries a client's current declarations back when the router asks.
        rules += [rule(name, "publish", ["put", "reply"], "ingress", pub),
                  # zenoh-ext's publisher cache for late subscribers, and their detection
                  rule(name, "publish-cache", ["put", "liveliness_token", "declare_queryable", "reply"], "ingress",
                       adv(pub, "pub")),
                  # late subscribers query `<key>/@adv/**`, all of a topic's caches at once
                  rule(name, "publish-cache-calls", ["query"], "egress", [f"{k}/@adv/**" for k in pub]),
                  rule(name, "publish-detect", ["declare_liveliness_subscriber", "liveliness_query"], "ingress",
                       adv(pub, "*")),
                  rule(name, "publish-detected", ["reply"], "egress", adv(pub, "*"))]
    if sub:
        everything = sub == ["**"]
        # The cache and heartbeats are read under `<key>/@adv/**` (zenoh-ext queries and
        # subscribes there, a subscriber announces itself under `@adv/sub`).
        cache = ["**/@adv/**"] if everything else [f"{k}/@adv/**" for k in sub]
        rules += [rule(name, "subscribe", ["declare_subscriber", "reply"], "ingress", sub),
                  # a late subscriber's query of the cache is answered with samples on the topic's key
                  rule(name, "subscribe-samples", ["put", "reply"], "egress", sub),
                  rule(name, "subscribe-announce", ["liveliness_token", "reply"], "ingress",
                       ["**/@adv/sub/**"] if everything else adv(sub, "sub")),
                  rule(name, "subscribe-cache", ["declare_subscriber", "query", "declare_liveliness_subscriber",
                                                 "liveliness_query"], "ingress", cache),
                  rule(name, "subscribe-cache-replies", ["put", "reply"], "egress", cache)]
    if serve:
        rules += [rule(name, "serve", ["declare_queryable", "reply"], "ingress", serve),
                  rule(name, "serve-calls", ["query"], "egress", serve)]
    if call:
        rules += [rule(name, "call", ["query"], "ingress", call),
                  rule(name, "call-replies", ["reply"], "egress", call)]
    # The graph: read all of it; announce the node, and each entity of a kind and name the
    # role has (`**` subscribers announce any subscription).
    tokens = ["@ros2_lv/*/*/*/*/NN/**"]
    for kind, code in TOKEN_KIND.items():
        for n in role[kind]:
            tokens.append(f"@ros2_lv/*/*/*/*/{code}/**" if n == "**" else
                          f"@ros2_lv/*/*/*/*/{code}/*/*/*/{token_name(n)}/**")
    rules += [rule(name, "graph", ["declare_liveliness_subscriber", "liveliness_query"], "ingress",
                   ["@ros2_lv/**"]),
              rule(name, "graph-replies", ["reply"], "egress", ["@ros2_lv/**"]),
              rule(name, "graph-announce", ["liveliness_token", "reply"], "ingress", tokens)]
    return rules


def access_control(roles, enclaves):
    """The router's `access_control` section for the enclaves given, {enclave: role}."""
    used = sorted(set(enclaves.values()), key=list(roles).index)
    rules, subjects, policies = [], [], []
    for name in used:
        ids = []
        for r in role_rules(name, roles[name]):
            rules.append(r)
            ids.append(r["id"])
        subjects.append({"id": name, "cert_common_names": sorted(e for e, r in enclaves.items() if r == name)})
        policies.append({"rules": ids, "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def router_config(roles, enclaves, tls, listen):
    ca, key, cert = tls
    lines = [f"// {enclave}: {role}" for enclave, role in sorted(enclaves.items())]
    config = {
        "mode": "router",
        "listen": {"endpoints": [listen]},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"link": {"tls": {"root_ca_certificate": ca, "enable_mtls": True,
                                       "listen_private_key": key, "listen_certificate": cert}}},
        "access_control": access_control(roles, enclaves),
    }
    header = ("// The router: mutual TLS (no certificate from this keystore's CA, no link) and access\n"
              "// control by role, default deny (written by scripts/make-keystore from the roles file;\n"
              "// any other certificate gets nothing). The identities and their roles:\n")
    return header + "\n".join(lines) + "\n" + json.dumps(config, indent=2) + "\n"


def write_atomically(path, text):
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def main(argv=None):
    parser = argparse.ArgumentParser(prog="zenoh_acl.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--roles", required=True, help="roles file (TOML)")
    parser.add_argument("--output", help="router config to write (JSON5); without it, only check")
    parser.add_argument("--tls", nargs=3, metavar=("CA", "KEY", "CERT"), help="the router's TLS files")
    parser.add_argument("--listen", default="tls/localhost:7447")
    parser.add_argument("enclaves", nargs="+", help="ENCLAVE or ENCLAVE=ROLE")
    args = parser.parse_args(argv)
    try:
        roles = load_roles(args.roles)
        enclaves = assign(args.enclaves, roles)
    except RoleError as e:
        sys.exit(f"zenoh_acl: {e}")
    if args.output:
        if not args.tls:
            sys.exit("zenoh_acl: --output needs --tls CA KEY CERT")
        write_atomically(args.output, router_config(roles, enclaves, args.tls, args.listen))
    for enclave, role in enclaves.items():
        print(f"{enclave}={role}")


if __name__ == "__main__":
    main()
