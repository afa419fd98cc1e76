"""Validates a journal copy written by `tandem journal foxglove` with third-party readers:
every message on /tandem/scene against Foxglove's JSON Schema of foxglove.SceneUpdate, every
message on /tandem/tf against foxglove.FrameTransform (the `jsonschema` package), all read with
Python's `mcap`. Prints a JSON summary for the Rust test.

Usage: python3 check_foxglove.py DERIVED.mcap SCHEMA_DIR
(SCHEMA_DIR: assets/foxglove, the schemas as npm @foxglove/schemas 2.1.0 prints them)
"""
import copy
import json
import os
import sys

try:
    from mcap.reader import make_reader
    import jsonschema
except ImportError as e:
    sys.exit(f"a Python package is missing ({e}): run `bash tools/setup.sh`")

TOPICS = {"/tandem/scene": "SceneUpdate", "/tandem/tf": "FrameTransform"}


def main(path, schema_dir):
    validators = {}
    files = {}
    for topic, name in TOPICS.items():
        with open(os.path.join(schema_dir, f"{name}.json"), "rb") as f:
            files[topic] = f.read()
        schema = json.loads(files[topic])
        cls = jsonschema.validators.validator_for(schema, default=jsonschema.Draft202012Validator)
        cls.check_schema(schema)
        validators[topic] = cls(schema)
    counts, invalid = {}, []
    entities, hull_kinds, children, plan_points = set(), {}, set(), 0
    deletions = 0
    first_scene = None
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic not in TOPICS:
                continue
            if schema.data != files[channel.topic]:
                invalid.append(f"{channel.topic}: the recorded schema is not Foxglove's file")
            if schema.name != "foxglove." + TOPICS[channel.topic] or schema.encoding != "jsonschema" \
                    or channel.message_encoding != "json":
                invalid.append(f"{channel.topic}: schema {schema.name} {schema.encoding} {channel.message_encoding}")
            msg = json.loads(message.data)
            errors = list(validators[channel.topic].iter_errors(msg))
            if errors:
                invalid.append(f"{channel.topic} at {message.log_time}: {errors[0].message}")
            if channel.topic == "/tandem/tf":
                children.add(msg["child_frame_id"])
                continue
            if first_scene is None:
                first_scene = msg
            deletions += len(msg["deletions"])
            for e in msg["entities"]:
                entities.add(e["id"])
                if e["id"].startswith("hull/"):
                    mode = {kv["key"]: kv["value"] for kv in e["metadata"]}["mode"]
                    kind = "triangles" if e["triangles"] and not e["lines"] else \
                        "line_list" if e["lines"] and all(l["type"] == 2 for l in e["lines"]) else "other"
                    if kind == "triangles" and not all(t["color"]["a"] < 1 for t in e["triangles"]):
                        kind = "opaque triangles"
                    hull_kinds.setdefault(mode, set()).add(kind)
                if e["id"].startswith("plan/"):
                    plan_points += sum(len(l["points"]) for l in e["lines"])
    # the validator is not vacuous: a message without a required field fails
    broken = copy.deepcopy(first_scene)
    del broken["entities"][0]["frame_locked"]
    broken_fails = not validators["/tandem/scene"].is_valid(broken)
    print(json.dumps({
        "counts": counts, "invalid": invalid[:20], "invalid_count": len(invalid),
        "entities": sorted(entities), "hull_kinds": {k: sorted(v) for k, v in hull_kinds.items()},
        "tf_children": sorted(children), "plan_points": plan_points, "deletions": deletions,
        "metadata": meta, "broken_fails": broken_fails,
    }))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
