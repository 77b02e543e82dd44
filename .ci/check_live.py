#!/usr/bin/env python3
"""Independent client of `demae triaxial --live`: the Foxglove WebSocket protocol v1
(subprotocol `foxglove.sdk.v1`, formerly `foxglove.websocket.v1`) spoken with the PyPI `websockets` package, not with our code or the SDK.

Connects (retrying while the run starts), reads `serverInfo` and the `advertise` messages,
subscribes to /specimen/particles and /test/state, receives binary `messageData` frames
(opcode 1: subscription id u32, log time u64, payload; little-endian) and decodes them with the
advertised schemas: protobuf from the base64 FileDescriptorSet for the SDK's `foxglove.SceneUpdate`,
JSON for our `dem.TestState`. Passes when it has seen --frames particle frames (each drawing as
many spheres as its `shown` metadata says, and at least one) and --frames state samples (with
`sim_time_s`, `step`, `stage` and `deviatoric_stress_mpa` once loading has begun).

    check_live.py (--url ws://HOST:PORT | --url-from LOGFILE) [--timeout 300] [--frames 3]

--url-from reads the address from the run's stderr (`live: ws://...`), for port 0.
Exits 0 on success, 1 with the reason otherwise. Needs: pip install -r .ci/requirements-live.txt
"""

import argparse
import asyncio
import base64
import json
import re
import struct
import sys
import time

try:
    import websockets
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
except ImportError as e:  # pragma: no cover
    sys.exit(f"check_live: missing Python package ({e}); pip install -r .ci/requirements-live.txt")

# The Foxglove WebSocket protocol v1 (formerly named `foxglove.websocket.v1`; the SDK 0.30 server
# negotiates it as `foxglove.sdk.v1`, channel advertisements with inline schemas).
SUBPROTOCOL = "foxglove.sdk.v1"
WANTED = {"/specimen/particles": "foxglove.SceneUpdate", "/test/state": "dem.TestState"}


def protobuf_class(schema_name, schema_b64):
    """The message class of `schema_name` from a base64 FileDescriptorSet."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def url_from(path, deadline):
    while time.monotonic() < deadline:
        try:
            with open(path, encoding="utf-8", errors="replace") as f:
                m = re.search(r"live: (ws://\S+)", f.read())
            if m:
                return m.group(1)
        except OSError:
            pass
        time.sleep(0.2)
    raise SystemExit(f"check_live: no 'live: ws://...' line in {path}")


async def connect(url, deadline):
    last = None
    while time.monotonic() < deadline:
        try:
            return await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
        except (OSError, websockets.exceptions.InvalidHandshake) as e:
            last = e
            await asyncio.sleep(0.3)
    raise SystemExit(f"check_live: cannot connect to {url}: {last}")


async def run(args):
    deadline = time.monotonic() + args.timeout
    url = args.url or url_from(args.url_from, deadline)
    ws = await connect(url, deadline)
    print(f"check_live: connected to {url}, subprotocol {ws.subprotocol}")
    if ws.subprotocol != SUBPROTOCOL:
        return f"the server chose subprotocol {ws.subprotocol!r}, not {SUBPROTOCOL}"
    server_info = None
    subs = {}  # subscription id -> (topic, decode)
    seen = {t: 0 for t in WANTED}
    spheres = []
    state = None
    next_sub = 1
    async with ws:
        while time.monotonic() < deadline:
            if server_info and all(n >= args.frames for n in seen.values()):
                break
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=max(0.1, deadline - time.monotonic()))
            except asyncio.TimeoutError:
                break
            except websockets.exceptions.ConnectionClosed as e:
                return f"the server closed the connection ({e}) after {seen}"
            if isinstance(raw, str):
                msg = json.loads(raw)
                op = msg.get("op")
                if op == "serverInfo":
                    server_info = msg
                    print(f"serverInfo: name={msg.get('name')!r} capabilities={msg.get('capabilities')} "
                          f"encodings={msg.get('supportedEncodings')}")
                elif op == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        print(f"advertise: {ch['topic']} id={ch['id']} encoding={ch['encoding']} "
                              f"schema={ch['schemaName']}")
                        want = WANTED.get(ch["topic"])
                        if want is None or any(t == ch["topic"] for t, _ in subs.values()):
                            continue
                        if ch["schemaName"] != want:
                            return f"{ch['topic']} advertised with schema {ch['schemaName']}, not {want}"
                        if ch["encoding"] == "protobuf":
                            cls = protobuf_class(ch["schemaName"], ch["schema"])
                            decode = cls.FromString
                        elif ch["encoding"] == "json":
                            json.loads(ch["schema"])  # the advertised JSON schema parses
                            decode = json.loads
                        else:
                            return f"{ch['topic']}: unexpected encoding {ch['encoding']}"
                        subs[next_sub] = (ch["topic"], decode)
                        new.append({"id": next_sub, "channelId": ch["id"]})
                        next_sub += 1
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                        print(f"subscribe: {new}")
                continue
            if not raw or raw[0] != 1:
                continue  # other binary opcodes (time, ...)
            sub_id, log_time = struct.unpack_from("<IQ", raw, 1)
            if sub_id not in subs:
                return f"messageData for unknown subscription {sub_id}"
            topic, decode = subs[sub_id]
            doc = decode(raw[13:])
            seen[topic] += 1
            if topic == "/specimen/particles":
                if len(doc.entities) != 1:
                    return f"particles frame with {len(doc.entities)} entities"
                e = doc.entities[0]
                meta = {kv.key: kv.value for kv in e.metadata}
                n = len(e.spheres)
                if n == 0 or int(meta.get("shown", -1)) != n or int(meta["total"]) < n:
                    return f"particles frame at {log_time}: {n} spheres, metadata {meta}"
                if e.frame_id != "specimen":
                    return f"particles in frame {e.frame_id!r}"
                spheres.append((n, int(meta["total"])))
            else:
                for k in ("sim_time_s", "step", "stage", "tensile_cracks"):
                    if k not in doc:
                        return f"state without {k}: {doc}"
                state = doc
    if server_info is None:
        return "no serverInfo"
    missing = [t for t in WANTED if seen[t] < args.frames]
    if missing:
        return f"not enough messages within {args.timeout} s: {seen} (wanted {args.frames} of each)"
    if not any("deviatoric_stress_mpa" in d for d in [state]):
        return f"the last state has no deviatoric_stress_mpa: {state}"
    print(f"check_live: OK: {seen['/specimen/particles']} particle frames "
          f"({spheres[0][0]} of {spheres[0][1]} spheres drawn), {seen['/test/state']} state samples, "
          f"last: step {state['step']}, q = {state['deviatoric_stress_mpa']:.3f} MPa")
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--url")
    g.add_argument("--url-from", metavar="LOGFILE")
    ap.add_argument("--timeout", type=float, default=300.0)
    ap.add_argument("--frames", type=int, default=3)
    args = ap.parse_args()
    fault = asyncio.run(run(args))
    if fault:
        print(f"check_live: FAIL: {fault}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
