"""What would bring a dataset's MCAP log under issue 30's 60 MB, with the same messages?

Question: the MCAP export is Foxglove protobuf in zstd chunks (mcap's defaults: level 3, 1 MB
chunks, every index). Re-write the first ``--steps`` states of an exported log with one change
at a time and compare the bytes: lossless ones (zstd level and chunk size; leaving out the
message indexes, which mcap writes uncompressed after each chunk, 16 bytes per message) and
lossy ones (every double of ``/tf``, ``/object/pose`` and ``/joint_states`` rounded to a
multiple of 2^-bits: zstd cannot shorten a double's random low mantissa bits, and the log's
values are shown, not integrated; the LeRobot and robomimic copies keep full precision). Each
variant holds the same messages, in the same order, with the same times.

Usage: python -m benchmarks.mcap_size DATASET_DIR [--steps 11250]
Output: benchmarks/results/mcap_size/<robot>__<object>.json, and a table.
"""

from __future__ import annotations

import argparse
import io
import json
import time
from pathlib import Path

import numpy as np
import zstandard
from mcap.reader import make_reader
from mcap.writer import IndexType, Writer

from pipeline.formats.mcap import decoder_factories
from pipeline.util.atomic import write_json
from pipeline.util.paths import REPO_ROOT

OUT = REPO_ROOT / "benchmarks" / "results" / "mcap_size"
NO_MESSAGE_INDEX = IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA
#: name → (position/rotation grid bits, velocity grid bits, zstd level, chunk MB, indexes)
VARIANTS = {
    "as exported (level 3, 1 MB)": (None, None, 3, 1, IndexType.ALL),
    "zstd level 9, 4 MB chunks": (None, None, 9, 4, IndexType.ALL),
    "zstd level 19, 4 MB chunks": (None, None, 19, 4, IndexType.ALL),
    "no message indexes": (None, None, 3, 1, NO_MESSAGE_INDEX),
    "rounded to 2^-20 (1 µm)": (20, 20, 3, 1, IndexType.ALL),
    "rounded to 2^-16 (15 µm)": (16, 16, 3, 1, IndexType.ALL),
    "2^-16, velocities 2^-12": (16, 12, 3, 1, IndexType.ALL),
    "2^-16, velocities 2^-12, level 9, 4 MB": (16, 12, 9, 4, IndexType.ALL),
    "2^-14 (61 µm), velocities 2^-12": (14, 12, 3, 1, IndexType.ALL),
    "2^-14, velocities 2^-12, level 9, 4 MB": (14, 12, 9, 4, IndexType.ALL),
    "2^-12 (0.24 mm), velocities 2^-10": (12, 10, 3, 1, IndexType.ALL),
    "2^-12, velocities 2^-10, level 9, 4 MB": (12, 10, 9, 4, IndexType.ALL),
    "2^-12, velocities 2^-10, 4 MB": (12, 10, 3, 4, IndexType.ALL),
    "2^-12, velocities 2^-10, 16 MB": (12, 10, 3, 16, IndexType.ALL),
    "2^-10 (1 mm), velocities 2^-8": (10, 8, 3, 1, IndexType.ALL),
}


def _grid(x: float, bits: int) -> float:
    return float(np.round(x * 2.0 ** bits) / 2.0 ** bits)


def rounded(message, topic: str, bits: int, velocity_bits: int):
    """A copy of ``message`` with its poses' and joints' doubles on a 2^-bits grid."""
    out = type(message)()
    out.CopyFrom(message)

    def on_grid(value, names):
        for name in names:
            setattr(value, name, _grid(getattr(value, name), bits))

    poses = ([(t.translation, t.rotation) for t in out.transforms] if topic == "/tf" else
             [(out.pose.position, out.pose.orientation)] if topic == "/object/pose" else [])
    for position, rotation in poses:
        on_grid(position, "xyz")
        on_grid(rotation, "xyzw")
    for joint in (out.joints if topic == "/joint_states" else []):
        joint.position = _grid(joint.position, bits)
        joint.velocity = _grid(joint.velocity, velocity_bits)
    return out


class _Level:
    """mcap's Writer compresses with ``zstandard.compress`` at its default level; this stands in
    for the module while a variant is written."""

    def __init__(self, level: int) -> None:
        self.compressor = zstandard.ZstdCompressor(level=level)

    def compress(self, data: bytes) -> bytes:
        return self.compressor.compress(data)


def write(items: list, bits, velocity_bits, level: int, chunk_mb: int,
          indexes) -> tuple[int, float]:
    """The bytes of ``items`` written as one variant, and the CPU seconds it took."""
    import mcap.writer

    original, mcap.writer.zstandard = mcap.writer.zstandard, _Level(level)
    try:
        started, buffer = time.process_time(), io.BytesIO()
        writer = Writer(buffer, chunk_size=chunk_mb << 20, index_types=indexes)
        writer.start(profile="", library="qd-grasp")
        schemas, channels = {}, {}
        for schema, channel, message, decoded in items:
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding,
                                                            schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id])
            data = message.data
            if bits is not None and channel.topic in ("/tf", "/object/pose", "/joint_states"):
                data = rounded(decoded, channel.topic, bits, velocity_bits).SerializeToString()
            writer.add_message(channels[channel.id], log_time=message.log_time,
                               publish_time=message.publish_time, data=data,
                               sequence=message.sequence)
        writer.finish()
        return len(buffer.getvalue()), time.process_time() - started
    finally:
        mcap.writer.zstandard = original


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dataset", type=Path, help="an exported dataset folder (grasps.mcap)")
    parser.add_argument("--steps", type=int, default=11250,
                        help="states of /tf to read (224-step episodes: 50 per 11,250)")
    args = parser.parse_args()
    path = args.dataset / "grasps.mcap"
    items, steps = [], 0
    with open(path, "rb") as handle:
        for schema, channel, message, decoded in make_reader(
                handle, decoder_factories=decoder_factories()).iter_decoded_messages():
            if channel.topic == "/tf":
                steps += 1
                if steps > args.steps:
                    break
            items.append((schema, channel, message, decoded))
    episodes = sum(1 for _, channel, _, d in items
                   if channel.topic == "/events" and d["event"] == "start")
    rows = []
    for name, variant in VARIANTS.items():
        size, seconds = write(items, *variant)
        rows.append({"variant": name, "bytes": size, "bytes_per_episode": size / episodes,
                     "write_cpu_s": round(seconds, 2)})
        print(f"{name}: {size / 1e6:.2f} MB ({size / rows[0]['bytes']:.0%})", flush=True)
    total = path.stat().st_size
    result = {"dataset": str(args.dataset), "file_bytes": total, "episodes_read": episodes,
              "states_read": min(steps, args.steps), "rows": rows}
    info = json.loads((args.dataset / "dataset_info.json").read_text())
    write_json(OUT / f"{info['robot']}__{info.get('object', args.dataset.name)}.json", result)
    print("\n| variant | MB per 100 episodes | of today | write CPU-s |\n|---|---|---|---|")
    for row in rows:
        print(f"| {row['variant']} | {row['bytes_per_episode'] * 100 / 1e6:.1f} | "
              f"{row['bytes'] / rows[0]['bytes']:.0%} | {row['write_cpu_s']} |")
    print(json.dumps({"episodes_read": episodes, "file_bytes": total}))


if __name__ == "__main__":
    main()
