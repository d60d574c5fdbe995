#!/usr/bin/env python3
"""An independent reader for koparka recordings: the official Python MCAP libraries decode every
message of every channel through the schemas embedded in the file, and the Foxglove topics are
checked against the foxglove-schemas-protobuf types. Usage: validate_mcap.py FILE.mcap..."""

import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Log_pb2 import Log

FOXGLOVE = {"foxglove.FrameTransforms": FrameTransforms, "foxglove.SceneUpdate": SceneUpdate, "foxglove.Log": Log}
EXPECTED = {"/tf": "foxglove.FrameTransforms", "/scene": "foxglove.SceneUpdate", "/contacts": "foxglove.SceneUpdate",
            "/state": "koparka.State", "/events": "koparka.Event", "/log": "foxglove.Log"}


def check(path):
    counts = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, "no summary section"
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == EXPECTED, f"topics and schemas: {topics}"
        last_t = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert message.log_time == message.publish_time, "log and publish time are the simulation time"
            assert message.log_time >= last_t.get(channel.topic, 0), f"{channel.topic} out of time order"
            last_t[channel.topic] = message.log_time
            assert decoded.DESCRIPTOR.full_name == schema.name, (decoded.DESCRIPTOR.full_name, schema.name)
            if schema.name in FOXGLOVE:
                # The bytes must parse as Foxglove's own compiled type, to the same message.
                ref = FOXGLOVE[schema.name]()
                ref.ParseFromString(message.data)
                assert ref.SerializeToString(deterministic=True) == decoded.SerializeToString(deterministic=True)
            if channel.topic == "/state":
                assert abs(decoded.t_s * 1e9 - message.log_time) <= 1, "state time matches log time"
                n = len(decoded.q_rad)
                assert n >= 1 and all(len(v) == n for v in (decoded.qd_rad_per_s, decoded.a_rad, decoded.phidot_rad_per_s))
            if channel.topic == "/tf":
                names = [t.child_frame_id for t in decoded.transforms]
                assert names[0] == "chassis", names
        stats = summary.statistics
        assert stats is not None and stats.message_count == sum(counts.values()), "statistics agree with the messages"
        attachments = list(reader.iter_attachments())
        assert any(a.media_type == "application/toml" for a in attachments), "the scene is attached"
        assert all(a.media_type in ("application/toml", "model/obj", "model/stl") for a in attachments), "only the scene and its files"
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        run = metadata["koparka.run"]
        for key in ("program", "scene_sha256", "integrator", "dt_s", "output_interval_s", "overrides"):
            assert key in run, f"metadata lacks {key}"
    return counts


def main(paths):
    passed = failed = 0
    for p in paths:
        try:
            counts = check(p)
            print(f"ok {p}: " + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
            passed += 1
        except Exception as e:  # report every file, then fail
            print(f"FAILED {p}: {type(e).__name__}: {e}")
            failed += 1
    print(f"{passed} passed, {failed} failed")
    return 1 if failed or not paths else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
