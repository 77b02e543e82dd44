#!/usr/bin/env python3
"""Read the files of an interrupted or killed demae run with independent readers.

--csv FILE...        every row parses with Python's csv module, with the header's field count,
                     and the file has at least --min-rows data rows;
--mcap-partial FILE  the Python `mcap` stream reader reads messages up to the last complete chunk
                     (an error is allowed only after at least one message: the open chunk);
--interrupted FILE   summary.json says "interrupted": true, with the stage and the step.
"""
import argparse
import csv
import json
import sys


def check_csv(path, min_rows):
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        n = 0
        for row in r:
            if len(row) != len(header):
                sys.exit(f"{path}: row {n + 2} has {len(row)} fields, the header {len(header)}")
            float(row[0])  # every file's first column is a number (step, id, event id)
            n += 1
    if n < min_rows:
        sys.exit(f"{path}: {n} data rows, expected at least {min_rows}")
    print(f"{path}: {n} rows, {len(header)} fields each")


def check_partial_mcap(path):
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    n, err = 0, None
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Message):
                    n += 1
        except Exception as e:  # the open chunk at the end of a killed file
            err = e
    if n == 0:
        sys.exit(f"{path}: no message could be read ({err!r})")
    print(f"{path}: {n} messages read up to the last complete chunk ({'then ' + type(err).__name__ if err else 'no error'})")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--csv", nargs="*", default=[])
    ap.add_argument("--min-rows", type=int, default=1)
    ap.add_argument("--mcap-partial")
    ap.add_argument("--interrupted")
    a = ap.parse_args()
    for p in a.csv:
        check_csv(p, a.min_rows)
    if a.mcap_partial:
        check_partial_mcap(a.mcap_partial)
    if a.interrupted:
        s = json.load(open(a.interrupted))
        if s.get("interrupted") is not True or not s.get("interrupted_stage") or not s.get("interrupted_at_step"):
            sys.exit(f"{a.interrupted}: not marked as interrupted: {s.get('interrupted')!r}")
        print(f"{a.interrupted}: interrupted in {s['interrupted_stage']} at step {s['interrupted_at_step']}")


main()
