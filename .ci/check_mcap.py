#!/usr/bin/env python3
"""Independent check of a demae MCAP file, with the PyPI `mcap` reader (not our code).

Lists the channels (topic, schema, encodings, message counts), checks that the file has a
summary section with statistics and chunk indexes, and decodes every message with the schema
embedded in the file for its channel:

* protobuf channels (the Foxglove SDK's well-known schemas, `foxglove.SceneUpdate`,
  `foxglove.Log`, `foxglove.FrameTransform`) are decoded with `mcap-protobuf-support` from the
  FileDescriptorSet stored in the file;
* JSON channels (our `dem.TestState`) are validated against their embedded JSON schema (the
  draft the schema declares in `$schema`, Draft 2020-12 when it declares none).

It then checks what the messages carry: every scene entity is in the frame `specimen` with its
timestamp equal to the message's log time, a particle frame draws as many spheres as its
`shown` metadata says (no more than `total`), the frame transform is world -> specimen, every
log line starts with the simulated time.

    check_mcap.py FILE [--expect-topics /a /b ...] [--min-messages N] [--counts-json OUT]

`--counts-json` writes, per topic, the message count and the primitives drawn (spheres,
cylinders, ...), whatever the encoding, so that two files can be compared.

Exits 0 if everything passes; otherwise prints each failure and exits 1 (2 for bad usage or
an unreadable file). Needs: pip install -r .ci/requirements-mcap.txt
"""

import argparse
import json
import sys
from collections import Counter, defaultdict

try:
    import jsonschema
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
    from google.protobuf.json_format import MessageToDict
except ImportError as e:  # pragma: no cover
    sys.exit(f"check_mcap: missing Python package ({e}); pip install -r .ci/requirements-mcap.txt")

MAX_ERRORS_SHOWN = 20
PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models")


def validator_for(schema_bytes):
    schema = json.loads(schema_bytes)
    cls = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
    cls.check_schema(schema)
    return cls(schema)


def to_dict(msg):
    """A decoded protobuf message as the JSON Foxglove would show (field names as in the schema,
    defaults included so that an empty list or a zero is present)."""
    return MessageToDict(msg, preserving_proto_field_name=True,
                         always_print_fields_with_no_presence=True)


def time_ns(t):
    """A foxglove Timestamp as nanoseconds (protobuf JSON gives a string, our JSON an object)."""
    if isinstance(t, dict):
        return int(t.get("sec", 0)) * 1_000_000_000 + int(t.get("nsec", 0))
    # google.protobuf.Timestamp -> RFC 3339 string
    from google.protobuf.timestamp_pb2 import Timestamp
    ts = Timestamp()
    ts.FromJsonString(t)
    return ts.seconds * 1_000_000_000 + ts.nanos


def check_content(schema_name, topic, doc, log_time, fail, tally):
    """Checks of what a decoded message carries; adds its primitives to `tally[topic]`."""
    where = f"{topic} at log time {log_time}"
    if schema_name == "foxglove.SceneUpdate":
        for e in doc.get("entities", []):
            if e.get("frame_id") != "specimen":
                fail(f"{where}: entity {e.get('id')!r} in frame {e.get('frame_id')!r}, not specimen")
            if time_ns(e.get("timestamp", {})) != log_time:
                fail(f"{where}: entity timestamp {e.get('timestamp')} is not the log time")
            meta = {kv["key"]: kv["value"] for kv in e.get("metadata", [])}
            if "sim_time_s" not in meta:
                fail(f"{where}: entity {e.get('id')!r} has no sim_time_s metadata")
            for p in PRIMITIVES:
                tally[topic][p] += len(e.get(p, []))
            if topic == "/specimen/particles":
                n = len(e.get("spheres", []))
                if "shown" not in meta or int(meta["shown"]) != n:
                    fail(f"{where}: {n} spheres but metadata shown = {meta.get('shown')}")
                elif int(meta["total"]) < n:
                    fail(f"{where}: {n} spheres drawn of {meta['total']} particles")
                tally[topic]["frames_min_spheres"] = min(tally[topic].get("frames_min_spheres", n), n)
                tally[topic]["particles_total"] = int(meta.get("total", 0))
    elif schema_name == "foxglove.FrameTransform":
        if (doc.get("parent_frame_id"), doc.get("child_frame_id")) != ("world", "specimen"):
            fail(f"{where}: transform {doc.get('parent_frame_id')} -> {doc.get('child_frame_id')}")
    elif schema_name == "foxglove.Log":
        if not str(doc.get("message", "")).startswith("[t = "):
            fail(f"{where}: log line without the simulated time: {doc.get('message')!r}")
    elif schema_name == "dem.TestState":
        for k in ("sim_time_s", "step", "stage", "tensile_cracks", "shear_cracks"):
            if k not in doc:
                fail(f"{where}: state without {k}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("file")
    ap.add_argument("--expect-topics", nargs="*", default=[], metavar="TOPIC",
                    help="topics that must be present with at least one message")
    ap.add_argument("--min-messages", type=int, default=1, help="least number of messages in the file")
    ap.add_argument("--counts-json", metavar="OUT", help="write per-topic counts and primitives here")
    args = ap.parse_args()

    failures = []

    def fail(msg):
        failures.append(msg)
        if len(failures) <= MAX_ERRORS_SHOWN:
            print(f"FAIL: {msg}")

    try:
        f = open(args.file, "rb")
    except OSError as e:
        print(f"check_mcap: cannot open {args.file}: {e}")
        return 2
    with f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        if summary is None:
            print(f"FAIL: {args.file} has no summary section (Foxglove would have to scan it)")
            return 1
        print(f"{args.file}: profile={header.profile!r} library={header.library!r}")
        stats = summary.statistics
        if stats is None:
            fail("no statistics record in the summary")
        if not summary.chunk_indexes:
            fail("no chunk indexes in the summary (unchunked or unindexed file)")
        compressions = Counter(ci.compression or "none" for ci in summary.chunk_indexes)
        print(f"chunks: {sum(compressions.values())} ({', '.join(f'{k}: {v}' for k, v in compressions.items())})")
        for md in reader.iter_metadata():
            print(f"metadata {md.name}: {dict(md.metadata)}")

        protobuf = DecoderFactory()
        decoders = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            if schema is None:
                fail(f"channel {ch.topic} refers to unknown schema id {ch.schema_id}")
                continue
            pair = (ch.message_encoding, schema.encoding)
            try:
                if pair == ("json", "jsonschema"):
                    v = validator_for(schema.data)
                    decoders[cid] = lambda data, v=v: (json.loads(data), list(v.iter_errors(json.loads(data))))
                elif pair == ("protobuf", "protobuf"):
                    dec = protobuf.decoder_for(ch.message_encoding, schema)
                    if dec is None:
                        raise ValueError("no protobuf decoder for it")
                    decoders[cid] = lambda data, dec=dec: (to_dict(dec(data)), [])
                else:
                    fail(f"channel {ch.topic}: message encoding {pair[0]!r} with schema encoding {pair[1]!r}")
            except Exception as e:  # noqa: BLE001 - report any bad schema
                fail(f"schema {schema.name} of {ch.topic} cannot be used: {e}")

        counts = Counter()
        invalid = Counter()
        tally = defaultdict(Counter)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] += 1
            dec = decoders.get(channel.id)
            if dec is None:
                continue
            try:
                doc, errors = dec(message.data)
            except Exception as e:  # noqa: BLE001 - any decode failure is a failure
                invalid[channel.topic] += 1
                fail(f"{channel.topic} message {counts[channel.topic]} (log time {message.log_time}) "
                     f"does not decode as {schema.name}: {e}")
                continue
            if errors:
                invalid[channel.topic] += 1
                e = min(errors, key=lambda e: len(e.path))
                where = "/".join(str(p) for p in e.absolute_path) or "(root)"
                fail(f"{channel.topic} message {counts[channel.topic]} (log time {message.log_time}) "
                     f"fails {schema.name} at {where}: {e.message[:300]}")
                continue
            check_content(schema.name, channel.topic, doc, message.log_time, fail, tally)

    print(f"{'topic':28} {'schema':24} {'encoding':9} {'messages':>8} {'invalid':>7}  primitives")
    for cid, ch in sorted(summary.channels.items(), key=lambda kv: kv[1].topic):
        sname = summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas else "?"
        prims = ", ".join(f"{k} {v}" for k, v in sorted(tally[ch.topic].items()) if k in PRIMITIVES and v)
        print(f"{ch.topic:28} {sname:24} {ch.message_encoding:9} {counts[ch.topic]:8d} "
              f"{invalid[ch.topic]:7d}  {prims}")
        if stats is not None and stats.channel_message_counts.get(cid, 0) != counts[ch.topic]:
            fail(f"{ch.topic}: statistics say {stats.channel_message_counts.get(cid, 0)} messages, "
                 f"the file has {counts[ch.topic]}")

    topics = {ch.topic for ch in summary.channels.values()}
    for t in args.expect_topics:
        if t not in topics:
            fail(f"expected topic {t} is missing (topics: {', '.join(sorted(topics))})")
        elif counts[t] == 0:
            fail(f"expected topic {t} has no messages")
    total = sum(counts.values())
    if total < args.min_messages:
        fail(f"only {total} messages, expected at least {args.min_messages}")

    if args.counts_json:
        out = {t: {"messages": counts[t], **dict(tally[t])} for t in sorted(topics)}
        with open(args.counts_json, "w") as fh:
            json.dump(out, fh, indent=1, sort_keys=True)
            fh.write("\n")

    if failures:
        extra = len(failures) - MAX_ERRORS_SHOWN
        if extra > 0:
            print(f"... and {extra} more failures")
        print(f"check_mcap: {args.file}: {len(failures)} failure(s) in {total} messages")
        return 1
    print(f"check_mcap: {args.file}: OK, {total} messages on {len(topics)} channels, all decoded and valid")
    return 0


if __name__ == "__main__":
    sys.exit(main())
