"""Reads a Tandem journal with the third-party `mcap` package and prints a JSON summary.

Usage: python3 read_journal.py JOURNAL.mcap
"""
import json
import sys

try:
    from mcap.reader import make_reader
except ImportError:
    sys.exit("the Python package `mcap` is missing: run `bash tools/setup.sh` (or `pip install mcap`)")


def main(path):
    topics = {}
    first_edit = None
    schemas = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        profile = reader.get_header().profile
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, message in reader.iter_messages():
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            schemas[channel.topic] = {"name": schema.name, "encoding": schema.encoding,
                                      "message_encoding": channel.message_encoding}
            json.loads(schema.data)  # every schema is valid JSON
            if channel.topic == "/tandem/edit" and first_edit is None:
                first_edit = json.loads(message.data)
    print(json.dumps({
        "topics": topics,
        "schemas": schemas,
        "first_edit": first_edit,
        "profile": profile,
        "metadata": {k: sorted(v.keys()) for k, v in metadata.items()},
        "format_version": metadata.get("tandem", {}).get("format_version"),
        "statistics_messages": summary.statistics.message_count if summary and summary.statistics else None,
    }))


if __name__ == "__main__":
    main(sys.argv[1])
