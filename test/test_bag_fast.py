"""BagWriter's own chunk builder (snake_bag.chunk_builder) writes the bytes mcap's Writer does.

Each bag is written twice from the same add_topic / write / write_many / flush calls: through
the chunk builder (the default) and through mcap's ``Writer.add_message``
(``_fast_path = False``); every file of the two folders (the MCAP files and metadata.yaml)
must be byte-identical, for every chunk compression, chunks closed by flush, by size and by
the records of a topic's first message, files split by size and by duration, and log times
that go back and forth. mcap's reader and snake_bag's reader then read the same messages from
both, and they are the messages written. Also: write_many's semantics and the fallback to
mcap's add_message for an mcap other than the one the builder is pinned to.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import mcap
import pytest

pytest.importorskip("rclpy.serialization")

from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from test_bag import T0, TYPES, make_messages  # noqa: E402

from snake_bag import (  # noqa: E402
    BagError,
    BagWarning,
    BagWriter,
    bag_info,
    chunk_builder,
    read_bag,
)
from snake_bag import writer as writer_module  # noqa: E402


class PlainBagWriter(BagWriter):
    """Every message through mcap's Writer.add_message: the reference."""

    _fast_path = False


def _calls(rng, n_steps: int):
    """(topic, data, log_time, publish_time) of real suite messages, log times jittered so that
    they go back and forth within and across topics, some data as bytearray / memoryview."""
    out = []
    for i, (topic, _msg, t, raw) in enumerate(make_messages(rng, n_steps=n_steps)):
        log = t + int(rng.integers(-4000, 4000))
        data: bytes | bytearray | memoryview = raw
        if i % 7 == 3:
            data = bytearray(raw)
        elif i % 11 == 5:
            data = memoryview(raw)
        out.append((topic, data, log, None if i % 5 == 0 else log - 500))
    return out


def _write(cls, folder: Path, calls, *, flush_every: int = 0, **kwargs) -> Path:
    """The bag of ``calls``: write() and write_many() in turns of a few messages."""
    with cls(folder, flush_period_s=None, **kwargs) as writer:
        for topic in TYPES:
            writer.add_topic(topic, TYPES[topic])
        i = 0
        while i < len(calls):
            k = i // 5 % 3  # 5 single writes, then batches of 1..3
            if k == 0:
                writer.write(*calls[i])
                i += 1
            else:
                writer.write_many(calls[i : i + k])
                i += k
            if flush_every and i % flush_every < max(k, 1):
                writer.flush()
    return folder


def _mcap_messages(folder: Path):
    """(file, topic, log, publish, data) of every message, in file order, via mcap's reader."""
    out = []
    for path in sorted(folder.glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1])):
        with open(path, "rb") as f:
            reader = make_reader(f)
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                out.append(
                    (path.name, channel.topic, message.log_time, message.publish_time,
                     message.data)
                )
    return out


CASES = {
    # chunks closed by the periodic flush only
    "flush": dict(flush_every=97),
    # chunks closed by size, also by the schema and channel records of a topic's first message
    "chunk_size": dict(chunk_size=3000),
    "split_size": dict(flush_every=40, split_size_bytes=60_000),
    "split_size_small_chunks": dict(chunk_size=5000, split_size_bytes=45_000),
    "split_duration": dict(flush_every=64, split_duration_s=0.3),
}


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_chunk_builder_writes_the_bytes_of_mcap_writer(tmp_path, rng, compression, case):
    calls = _calls(rng, n_steps=150)  # 660 messages on 6 topics, 130 kB of CDR
    kwargs = dict(CASES[case], compression=compression)
    plain = _write(PlainBagWriter, tmp_path / "plain" / "bag", calls, **kwargs)
    fast = _write(BagWriter, tmp_path / "fast" / "bag", calls, **kwargs)
    names = sorted(p.name for p in plain.iterdir())
    assert names == sorted(p.name for p in fast.iterdir())
    assert "metadata.yaml" in names
    for name in names:
        assert (fast / name).read_bytes() == (plain / name).read_bytes(), name
    if case.startswith("split"):
        assert len(bag_info(fast)["files"]) >= 3
    # readers: mcap's and ours see the same messages, which are the ones written
    from_mcap = _mcap_messages(fast)
    assert from_mcap == _mcap_messages(plain)
    written = sorted((t, log, log if pub is None else pub, bytes(d)) for t, d, log, pub in calls)
    assert sorted(m[1:] for m in from_mcap) == written
    ours = [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in read_bag(fast)]
    assert ours == [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in read_bag(plain)]
    assert sorted(ours) == written
    assert [m[1] for m in ours] == sorted(m[1] for m in ours)  # merged in log-time order


def test_chunk_count_of_the_cases(tmp_path, rng, monkeypatch):
    """Several chunks per file where the byte comparison above relies on them, and chunks
    closed by the records of a topic's first message (the writer notes that the file grew)."""
    calls = _calls(rng, n_steps=150)
    closed_by_records: dict[str, int] = {}
    register = BagWriter._register

    def spy(self, info):
        before = self._stream.tell()
        channel_id = register(self, info)
        if self._stream.tell() != before:
            closed_by_records[case] = closed_by_records.get(case, 0) + 1
        return channel_id

    monkeypatch.setattr(BagWriter, "_register", spy)
    for case in ("flush", "chunk_size", "split_size_small_chunks"):
        folder = _write(BagWriter, tmp_path / case / "bag", calls, **CASES[case])
        for path in folder.glob("*.mcap"):
            with open(path, "rb") as f:
                summary = make_reader(f).get_summary()
            assert summary is not None and summary.statistics is not None
            assert summary.statistics.message_count > 0
            if case != "split_size_small_chunks":
                assert summary.statistics.chunk_count >= 5, (case, path.name)
    assert closed_by_records.get("chunk_size", 0) >= 1
    assert closed_by_records.get("split_size_small_chunks", 0) >= 1


def test_write_many_is_write_for_each_item(tmp_path):
    clock = serialize_message(Clock())
    items = [("/clock", clock, T0 + k, None if k % 2 else T0 - k) for k in range(10)]
    one = BagWriter(tmp_path / "one" / "bag", flush_period_s=None)
    many = BagWriter(tmp_path / "many" / "bag", flush_period_s=None)
    for w in (one, many):
        w.add_topic("/clock", TYPES["/clock"])
    for item in items:
        one.write(*item)
    many.write_many(iter(items))  # any iterable
    many.write_many([])
    assert many.message_count == one.message_count == 10
    # a bad item raises the error write() raises, after the items before it are written
    bad_items = [
        (("/clock", "text", T0 + 20, None), "must be bytes"),
        (("/clock", b"\x00\x01", T0 + 20, None), "too short"),
        (("/clock", clock, 1.5, None), "log_time_ns=1.5"),
        (("/clock", clock, True, None), "log_time_ns=True"),
        (("/clock", clock, T0 + 20, -1), r"must be in \[0, 2\^63-1\]"),
        (("/clock", clock, T0 + 20, 2.0), "publish_time_ns=2.0"),
        (("/other", clock, T0 + 20, None), "/other was not added"),
    ]
    for bad, match in bad_items:
        with pytest.raises(BagError, match=match):
            one.write(*bad)
        one.write("/clock", clock, T0 + 11)
        with pytest.raises(BagError, match=match):
            many.write_many([("/clock", clock, T0 + 11, None), bad, ("/clock", clock, T0, None)])
    with pytest.raises(BagError, match="is not"):
        many.write_many([("/clock", clock, T0)])
    with pytest.raises(BagError, match="is not"):
        many.write_many([None])
    assert many.message_count == one.message_count == 10 + len(bad_items)
    one.close()
    many.close()
    with pytest.raises(BagError, match="closed"):
        many.write_many([("/clock", clock, T0, None)])
    for name in ("bag_0.mcap", "metadata.yaml"):
        assert (tmp_path / "one" / "bag" / name).read_bytes() == (
            tmp_path / "many" / "bag" / name
        ).read_bytes()


def test_other_mcap_version_falls_back_to_add_message(tmp_path, monkeypatch):
    clock = serialize_message(Clock())
    monkeypatch.setattr(mcap, "__version__", "9.9.9")
    monkeypatch.setattr(writer_module, "_FAST_PATH_PROBLEM", [])
    assert "mcap 9.9.9 is installed" in chunk_builder.version_problem()
    with pytest.raises(chunk_builder.FastPathUnavailable, match="9.9.9"):
        chunk_builder.install(McapWriter(io.BytesIO()))
    with pytest.warns(BagWarning, match="Writer.add_message .* mcap 9.9.9 is installed"):
        first = BagWriter(tmp_path / "a" / "bag", flush_period_s=None)
    assert not first._fast
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once per process
        second = BagWriter(tmp_path / "b" / "bag", flush_period_s=None)
    assert not second._fast
    monkeypatch.undo()
    third = BagWriter(tmp_path / "c" / "bag", flush_period_s=None)
    assert third._fast
    for w in (first, second, third):
        w.add_topic("/clock", TYPES["/clock"])
        w.write_many([("/clock", clock, T0 + k, None) for k in range(5)])
        w.close()
    data = [(tmp_path / x / "bag" / "bag_0.mcap").read_bytes() for x in "abc"]
    assert data[0] == data[1] == data[2]


def test_install_wants_a_new_chunking_writer():
    writer = McapWriter(io.BytesIO(), use_chunking=False)
    with pytest.raises(chunk_builder.FastPathUnavailable, match="new chunking"):
        chunk_builder.install(writer)
    builder, finalize = chunk_builder.install(McapWriter(io.BytesIO()))
    with pytest.raises(TypeError, match="BagWriter"):
        builder.add_message(None)
    finalize()  # nothing to write: no message yet
    assert builder.count == 0
