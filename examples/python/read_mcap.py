#!/usr/bin/env python3
"""Read a run's run.mcap with Python's `mcap` package and check it against its timeseries.csv.

    shoal run --mcap --out results          (a build with --features mcap)
    python3 examples/python/read_mcap.py results

It prints the channels with their schemas and message counts, and checks that the file holds
one message per topic per recorded step, at simulated time (t = 0 is the Unix epoch), and that
every follower's JSON records equal the CSV's columns exactly. Exit status 1 on a mismatch.
This is also how to get at a run's numbers from an MCAP file in your own scripts.
"""

import csv
import json
import math
import sys
from pathlib import Path

from mcap.reader import make_reader


def fail(message):
    print(f"read_mcap: {message}", file=sys.stderr)
    sys.exit(1)


def main():
    if len(sys.argv) != 2:
        fail("usage: read_mcap.py RUN_DIR (with run.mcap and timeseries.csv)")
    run = Path(sys.argv[1])
    with open(run / "timeseries.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        fail("timeseries.csv has no rows: nothing to compare (not evaluated)")
    followers = sorted({c.split(".")[0] for c in rows[0] if c.endswith(".ec_norm")})
    times_ns = [round(float(r["time"]) * 1e9) for r in rows]

    with open(run / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        stats = summary.statistics
        channels = {
            c.topic: (summary.schemas[c.schema_id].name, c.message_encoding,
                      stats.channel_message_counts.get(c.id, 0))
            for c in summary.channels.values()
        }
        for topic, (schema, encoding, count) in sorted(channels.items()):
            print(f"{topic:<16} {schema:<26} {encoding:<9} {count:>7} messages")
        expected = {"/tf": ("foxglove.FrameTransforms", "protobuf", len(rows))}
        for name in followers:
            # a follower whose data is missing at a row (empty cells) has no record there
            present = sum(1 for r in rows if r[f"{name}.x"] != "")
            expected[f"/followers/{name}"] = ("shoal.Follower", "json", present)
        for topic, want in expected.items():
            if channels.get(topic) != want:
                fail(f"{topic}: {channels.get(topic)}, expected {want}")
        schema, encoding, scenes = channels.get("/scene", ("", "", 0))
        if (schema, encoding) != ("foxglove.SceneUpdate", "protobuf") or scenes < len(rows):
            fail(f"/scene: {channels.get('/scene')}")
        if (stats.message_start_time, stats.message_end_time) != (times_ns[0], times_ns[-1]):
            fail(f"time range {stats.message_start_time}–{stats.message_end_time} ns, "
                 f"expected {times_ns[0]}–{times_ns[-1]}")

        seen = {name: 0 for name in followers}
        topics = [f"/followers/{name}" for name in followers]
        for _, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            name = channel.topic.rsplit("/", 1)[1]
            record = json.loads(message.data)
            # the k-th record of a follower is the k-th row it has data at
            while seen[name] < len(rows) and rows[seen[name]][f"{name}.x"] == "":
                seen[name] += 1
            row = rows[seen[name]]
            if message.log_time != times_ns[seen[name]] or record["t"] != float(row["time"]):
                fail(f"{channel.topic}: record at {message.log_time} ns, row at {row['time']} s")
            for key, column in [("ec_norm", "ec_norm"), ("ee_norm", "ee_norm"),
                                ("hull_distance", "hull_distance")]:
                want = float(row[f"{name}.{column}"])
                if not (record[key] == want or (math.isnan(want) and record[key] is None)):
                    fail(f"{channel.topic} at t = {row['time']}: {key} {record[key]} != {want}")
            for c in "uvwqr":
                if record["tau"][c] != float(row[f"{name}.tau_{c}"]):
                    fail(f"{channel.topic} at t = {row['time']}: tau.{c}")
            seen[name] += 1
    print(f"read_mcap: {len(followers)} followers × {len(rows)} rows equal timeseries.csv; "
          f"{stats.message_count} messages from {times_ns[0] / 1e9} to {times_ns[-1] / 1e9} s")


if __name__ == "__main__":
    main()
