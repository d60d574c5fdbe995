//! The MCAP container as the recorder writes it: records laid out as the spec has them, messages encoded straight into the open chunk, each chunk compressed whole when it fills, indexes and summary at the end.
//!
//! Why not the `mcap` crate's writer (still used to read records back): it pushes every field of
//! every message through a streaming compressor, seven calls a message, and that bookkeeping cost
//! nearly as much as the compression itself (callgrind: 13 100 instructions a state in its write
//! path, 7 900 of them compressing). Here a message is one append to a buffer, and a chunk is
//! handed to zstd once. Written uncompressed, the file is byte for byte what `mcap::Writer` writes
//! for the same calls (a test holds it to that), so every reader that opened our recordings still
//! does. Unlike `mcap::Writer` it checks nothing of what it is handed (channels name schemas added
//! before them, messages channels; debug builds assert it): its one caller is the recorder.

use std::collections::BTreeMap;
use std::io::{self, Write};

/// The eight bytes at both ends of every MCAP file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// Opcodes of the records written here (MCAP spec, "Records").
mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const MESSAGE_INDEX: u8 = 0x07;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const ATTACHMENT: u8 = 0x09;
    pub const ATTACHMENT_INDEX: u8 = 0x0A;
    pub const STATISTICS: u8 = 0x0B;
    pub const METADATA: u8 = 0x0C;
    pub const METADATA_INDEX: u8 = 0x0D;
    pub const SUMMARY_OFFSET: u8 = 0x0E;
    pub const DATA_END: u8 = 0x0F;
}

/// How chunks are stored.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Packing {
    None,
    /// zstd at this level (negative levels are its fast ones).
    Zstd(i32),
}

/// A record's body, built little-endian as the spec lays it out.
#[derive(Default)]
struct Body(Vec<u8>);

impl Body {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    /// A string or a short byte array: its length as a `u32`, then its bytes.
    fn bytes32(&mut self, b: &[u8]) -> &mut Self {
        self.u32(b.len() as u32);
        self.0.extend_from_slice(b);
        self
    }
    fn str(&mut self, s: &str) -> &mut Self {
        self.bytes32(s.as_bytes())
    }
    /// A map: its entries' length in bytes as a `u32`, then the entries in key order.
    fn string_map(&mut self, m: &BTreeMap<String, String>) -> &mut Self {
        let len: usize = m.iter().map(|(k, v)| 8 + k.len() + v.len()).sum();
        self.u32(len as u32);
        for (k, v) in m {
            self.str(k).str(v);
        }
        self
    }
    fn int_map(&mut self, m: &BTreeMap<u16, u64>) -> &mut Self {
        self.u32((m.len() * 10) as u32);
        for (k, v) in m {
            self.u16(*k).u64(*v);
        }
        self
    }
}

/// A record's opcode and length, then its body.
fn record(op: u8, body: &[u8], out: &mut Vec<u8>) {
    out.push(op);
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
}

struct Schema {
    id: u16,
    name: String,
    encoding: String,
    data: Vec<u8>,
}

struct Channel {
    id: u16,
    schema_id: u16,
    topic: String,
    encoding: String,
}

/// The file's bytes as they go out: where the next record starts, the data section's CRC so far.
struct Out<W: Write> {
    sink: W,
    /// Bytes handed to the sink so far: the next record's offset in the file.
    at: u64,
    /// The CRC of every byte of the data section so far (from the magic on).
    crc: crc32fast::Hasher,
    /// A write to the sink failed: see [`Out::emit`].
    failed: bool,
}

impl<W: Write> Out<W> {
    /// Bytes of the data section, straight to the sink. After a failed write the sink holds an
    /// unknown part of the bytes, so nothing more is written (a chunk written again after its
    /// torn start would read as damage): every later call fails too.
    fn emit(&mut self, bytes: &[u8]) -> io::Result<()> {
        if self.failed {
            return Err(io::Error::other("an earlier write to the recording failed"));
        }
        if let Err(e) = self.sink.write_all(bytes) {
            self.failed = true;
            return Err(e);
        }
        self.crc.update(bytes);
        self.at += bytes.len() as u64;
        Ok(())
    }

    fn emit_record(&mut self, op: u8, body: &[u8]) -> io::Result<()> {
        let mut head = [0u8; 9];
        head[0] = op;
        head[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
        self.emit(&head)?;
        self.emit(body)
    }
}

/// An MCAP file being written to `sink`, front to back (no seeking: a chunk's header is written
/// once its packed size is known).
pub struct Container<W: Write> {
    out: Out<W>,
    /// zstd's context for the chunks, or none to store them as they are.
    zstd: Option<zstd::bulk::Compressor<'static>>,
    /// A chunk is closed before the message that would take it past this many bytes.
    chunk_bytes: usize,
    /// The open chunk's records, uncompressed; empty when no chunk is open.
    chunk: Vec<u8>,
    chunk_bounds: Option<(u64, u64)>,
    /// Per channel id, the open chunk's messages: (log time, offset in the chunk).
    chunk_messages: Vec<Vec<(u64, u64)>>,
    /// Reused for every packed chunk.
    packed: Vec<u8>,
    schemas: Vec<Schema>,
    channels: Vec<Channel>,
    /// Chunk, attachment and metadata indexes, as finished record bodies.
    chunk_indexes: Vec<Vec<u8>>,
    attachment_indexes: Vec<Vec<u8>>,
    metadata_indexes: Vec<Vec<u8>>,
    /// Messages written, per channel id.
    message_counts: Vec<u64>,
    bounds: Option<(u64, u64)>,
}

impl<W: Write> Container<W> {
    /// Starts a file: magic and header (an empty profile, `library` naming the writer).
    pub fn new(sink: W, library: &str, packing: Packing, chunk_bytes: usize) -> io::Result<Self> {
        let zstd = match packing {
            Packing::None => None,
            Packing::Zstd(level) => Some(zstd::bulk::Compressor::new(level)?),
        };
        let mut c = Self {
            out: Out { sink, at: 0, crc: crc32fast::Hasher::new(), failed: false },
            zstd,
            chunk_bytes,
            chunk: Vec::new(),
            chunk_bounds: None,
            chunk_messages: Vec::new(),
            packed: Vec::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            chunk_indexes: Vec::new(),
            attachment_indexes: Vec::new(),
            metadata_indexes: Vec::new(),
            message_counts: Vec::new(),
            bounds: None,
        };
        c.out.emit(MAGIC)?;
        let mut b = Body::default();
        b.str("").str(library);
        c.out.emit_record(op::HEADER, &b.0)?;
        Ok(c)
    }

    /// Adds a schema (written into the open chunk, and again in the summary); its id. A schema
    /// already added is not written again: its id is handed back, as `mcap::Writer` does.
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> u16 {
        if let Some(s) = self.schemas.iter().find(|s| s.name == name && s.encoding == encoding && s.data == data) {
            return s.id;
        }
        let id = self.schemas.len() as u16 + 1;
        self.schemas.push(Schema { id, name: name.into(), encoding: encoding.into(), data: data.to_vec() });
        let b = schema_body(self.schemas.last().expect("just added"));
        record(op::SCHEMA, &b, &mut self.chunk);
        id
    }

    /// Adds a channel with no metadata (into the open chunk, and again in the summary); its id.
    pub fn add_channel(&mut self, schema_id: u16, topic: &str, encoding: &str) -> u16 {
        debug_assert!(self.schemas.iter().any(|s| s.id == schema_id), "channel {topic} names schema {schema_id}, which was not added");
        let id = self.channels.len() as u16 + 1;
        self.channels.push(Channel { id, schema_id, topic: topic.into(), encoding: encoding.into() });
        let b = channel_body(self.channels.last().expect("just added"));
        record(op::CHANNEL, &b, &mut self.chunk);
        id
    }

    /// Writes a message on `channel` (an id from [`Self::add_channel`]) whose data `encode`
    /// appends to the buffer it is given: straight into the open chunk, with no copy. If `encode`
    /// fails, nothing of the message is left.
    pub fn message<E>(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), E>,
    ) -> io::Result<Result<(), E>> {
        debug_assert!(channel > 0 && usize::from(channel) <= self.channels.len(), "message on channel {channel}, which was not added");
        if self.chunk.len() > self.chunk_bytes {
            self.finish_chunk()?;
        }
        let start = self.chunk.len();
        self.chunk.push(op::MESSAGE);
        self.chunk.extend_from_slice(&[0; 8]);
        self.chunk.extend_from_slice(&channel.to_le_bytes());
        self.chunk.extend_from_slice(&sequence.to_le_bytes());
        self.chunk.extend_from_slice(&log_time.to_le_bytes());
        self.chunk.extend_from_slice(&publish_time.to_le_bytes());
        if let Err(e) = encode(&mut self.chunk) {
            self.chunk.truncate(start);
            return Ok(Err(e));
        }
        let len = (self.chunk.len() - start - 9) as u64;
        self.chunk[start + 1..start + 9].copy_from_slice(&len.to_le_bytes());
        let i = usize::from(channel);
        if self.chunk_messages.len() <= i {
            self.chunk_messages.resize_with(i + 1, Vec::new);
            self.message_counts.resize(i + 1, 0);
        }
        self.chunk_messages[i].push((log_time, start as u64));
        self.message_counts[i] += 1;
        self.chunk_bounds = Some(self.chunk_bounds.map_or((log_time, log_time), |(a, b)| (a.min(log_time), b.max(log_time))));
        self.bounds = Some(self.bounds.map_or((log_time, log_time), |(a, b)| (a.min(log_time), b.max(log_time))));
        Ok(Ok(()))
    }

    /// Closes the open chunk, if any: the chunk record (packed), then its message indexes.
    fn finish_chunk(&mut self) -> io::Result<()> {
        if self.chunk.is_empty() {
            return Ok(());
        }
        let offset = self.out.at;
        let uncompressed_crc = crc32fast::hash(&self.chunk);
        let (compression, data) = match &mut self.zstd {
            Some(z) => {
                self.packed.clear();
                self.packed.reserve(zstd::zstd_safe::compress_bound(self.chunk.len()));
                z.compress_to_buffer(&self.chunk[..], &mut self.packed)?;
                ("zstd", &self.packed)
            }
            None => ("", &self.chunk),
        };
        let (start_ns, end_ns) = self.chunk_bounds.unwrap_or((0, 0));
        let (compressed, uncompressed) = (data.len() as u64, self.chunk.len() as u64);
        let mut b = Body::default();
        b.u64(start_ns).u64(end_ns).u64(uncompressed).u32(uncompressed_crc).str(compression).u64(compressed);
        // The record's length counts the packed bytes that follow its header fields.
        let mut head = Vec::with_capacity(9 + b.0.len());
        head.push(op::CHUNK);
        head.extend_from_slice(&(b.0.len() as u64 + compressed).to_le_bytes());
        head.extend_from_slice(&b.0);
        self.out.emit(&head)?;
        self.out.emit(data)?;
        let length = self.out.at - offset;
        // Every channel's message index, one record each in channel order, in one write.
        let indexes_start = self.out.at;
        let mut offsets = BTreeMap::new();
        let mut indexes = Vec::new();
        for (id, messages) in self.chunk_messages.iter_mut().enumerate().filter(|(_, m)| !m.is_empty()) {
            offsets.insert(id as u16, indexes_start + indexes.len() as u64);
            let mut b = Body::default();
            b.u16(id as u16).u32((16 * messages.len()) as u32);
            for &(t, o) in messages.iter() {
                b.u64(t).u64(o);
            }
            record(op::MESSAGE_INDEX, &b.0, &mut indexes);
            messages.clear();
        }
        self.out.emit(&indexes)?;
        let mut c = Body::default();
        c.u64(start_ns)
            .u64(end_ns)
            .u64(offset)
            .u64(length)
            .int_map(&offsets)
            .u64(indexes.len() as u64)
            .str(compression)
            .u64(compressed)
            .u64(uncompressed);
        self.chunk_indexes.push(c.0);
        self.chunk.clear();
        self.chunk_bounds = None;
        Ok(())
    }

    /// Writes an attachment (outside any chunk: the open one is closed first).
    pub fn attach(&mut self, log_time: u64, create_time: u64, name: &str, media_type: &str, data: &[u8]) -> io::Result<()> {
        self.finish_chunk()?;
        let offset = self.out.at;
        let mut b = Body::default();
        b.u64(log_time).u64(create_time).str(name).str(media_type).u64(data.len() as u64);
        b.0.extend_from_slice(data);
        // The CRC covers every field before it.
        let crc = crc32fast::hash(&b.0);
        b.u32(crc);
        self.out.emit_record(op::ATTACHMENT, &b.0)?;
        let mut i = Body::default();
        i.u64(offset).u64(self.out.at - offset).u64(log_time).u64(create_time).u64(data.len() as u64).str(name).str(media_type);
        self.attachment_indexes.push(i.0);
        Ok(())
    }

    /// Writes a metadata record (outside any chunk: the open one is closed first).
    pub fn metadata(&mut self, name: &str, entries: &BTreeMap<String, String>) -> io::Result<()> {
        self.finish_chunk()?;
        let offset = self.out.at;
        let mut b = Body::default();
        b.str(name).string_map(entries);
        self.out.emit_record(op::METADATA, &b.0)?;
        let mut i = Body::default();
        i.u64(offset).u64(self.out.at - offset).str(name);
        self.metadata_indexes.push(i.0);
        Ok(())
    }

    /// Closes the last chunk and writes the data section's end, the summary (schemas, channels,
    /// statistics, chunk, attachment and metadata indexes), its offsets, the footer and the
    /// closing magic; hands back the sink, flushed.
    pub fn finish(mut self) -> io::Result<W> {
        self.finish_chunk()?;
        let crc = self.out.crc.clone().finalize();
        let mut b = Body::default();
        b.u32(crc);
        self.out.emit_record(op::DATA_END, &b.0)?;
        let summary_start = self.out.at;
        let mut s = Vec::new();
        let mut offsets: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |op: u8, bodies: &mut dyn Iterator<Item = Vec<u8>>, s: &mut Vec<u8>| {
            let start = s.len();
            for body in bodies {
                record(op, &body, s);
            }
            if s.len() > start {
                offsets.push((op, summary_start + start as u64, (s.len() - start) as u64));
            }
        };
        group(op::SCHEMA, &mut self.schemas.iter().map(schema_body), &mut s);
        group(op::CHANNEL, &mut self.channels.iter().map(channel_body), &mut s);
        let (start_ns, end_ns) = self.bounds.unwrap_or((0, 0));
        let mut st = Body::default();
        // Channels that carried messages, in id order, as the statistics record lists them.
        let counts: BTreeMap<u16, u64> =
            self.message_counts.iter().enumerate().filter(|(_, n)| **n > 0).map(|(id, n)| (id as u16, *n)).collect();
        st.u64(counts.values().sum())
            .u16(self.schemas.len() as u16)
            .u32(self.channels.len() as u32)
            .u32(self.attachment_indexes.len() as u32)
            .u32(self.metadata_indexes.len() as u32)
            .u32(self.chunk_indexes.len() as u32)
            .u64(start_ns)
            .u64(end_ns)
            .int_map(&counts);
        group(op::STATISTICS, &mut std::iter::once(st.0), &mut s);
        group(op::CHUNK_INDEX, &mut self.chunk_indexes.drain(..), &mut s);
        group(op::ATTACHMENT_INDEX, &mut self.attachment_indexes.drain(..), &mut s);
        group(op::METADATA_INDEX, &mut self.metadata_indexes.drain(..), &mut s);
        let summary_offset_start = summary_start + s.len() as u64;
        for (op, start, len) in offsets {
            let mut b = Body::default();
            b.u8(op).u64(start).u64(len);
            record(op::SUMMARY_OFFSET, &b.0, &mut s);
        }
        // The footer's CRC covers the summary and the footer up to the CRC itself.
        s.push(op::FOOTER);
        s.extend_from_slice(&20u64.to_le_bytes());
        s.extend_from_slice(&(if summary_offset_start > summary_start { summary_start } else { 0 }).to_le_bytes());
        s.extend_from_slice(&summary_offset_start.to_le_bytes());
        let crc = crc32fast::hash(&s);
        s.extend_from_slice(&crc.to_le_bytes());
        s.extend_from_slice(MAGIC);
        self.out.sink.write_all(&s)?;
        self.out.sink.flush()?;
        Ok(self.out.sink)
    }
}

fn schema_body(s: &Schema) -> Vec<u8> {
    let mut b = Body::default();
    b.u16(s.id).str(&s.name).str(&s.encoding).bytes32(&s.data);
    b.0
}

fn channel_body(c: &Channel) -> Vec<u8> {
    let mut b = Body::default();
    b.u16(c.id).u16(c.schema_id).str(&c.topic).str(&c.encoding).string_map(&BTreeMap::new());
    b.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::borrow::Cow;
    use std::io::Cursor;

    const CHUNK: usize = 4096;

    /// The same calls, made to both writers: attachments, metadata, a schema added twice, three
    /// channels, messages of every size from empty to several chunks' worth, metadata between
    /// them (which closes a chunk), more messages, metadata at the end.
    fn script(mut call: impl FnMut(Call)) {
        call(Call::Attach("scene.toml", "application/toml", b"title = \"x\"\n".to_vec()));
        call(Call::Attach("mesh.stl", "model/stl", vec![7u8; 3000]));
        call(Call::Metadata("koparka.run", &[("a", "1"), ("b", "two")]));
        call(Call::Schema("foxglove.Log", "protobuf", vec![1, 2, 3]));
        call(Call::Schema("koparka.State", "protobuf", vec![9; 40]));
        call(Call::Schema("foxglove.Log", "protobuf", vec![1, 2, 3]));
        call(Call::Channel(1, "/log"));
        call(Call::Channel(2, "/state"));
        call(Call::Channel(1, "/other"));
        let mut x = 0x2545_f491_4f6c_dd1du64;
        for i in 0..900u64 {
            // A small generator's bytes: messages that do not compress to nothing.
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let len = (x % 97) as usize + if i % 200 == 0 { 5000 } else { 0 };
            let data: Vec<u8> = (0..len).map(|k| (x >> (k % 8 * 8)) as u8 ^ (k as u8)).collect();
            call(Call::Message(1 + (x % 3) as u16, i as u32, i * 1000 + x % 500, data));
            if i == 450 {
                call(Call::Metadata("mid", &[]));
            }
        }
        call(Call::Message(2, 900, 5, Vec::new()));
        call(Call::Metadata("koparka.outcome", &[("outcome", "complete")]));
    }

    enum Call {
        Attach(&'static str, &'static str, Vec<u8>),
        Metadata(&'static str, &'static [(&'static str, &'static str)]),
        Schema(&'static str, &'static str, Vec<u8>),
        Channel(u16, &'static str),
        Message(u16, u32, u64, Vec<u8>),
    }

    fn map(entries: &[(&str, &str)]) -> BTreeMap<String, String> {
        entries.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect()
    }

    fn ours(packing: Packing) -> Vec<u8> {
        let mut c = Container::new(Vec::new(), "koparka test", packing, CHUNK).unwrap();
        script(|call| match call {
            Call::Attach(name, media, data) => c.attach(0, 0, name, media, &data).unwrap(),
            Call::Metadata(name, entries) => c.metadata(name, &map(entries)).unwrap(),
            Call::Schema(name, encoding, data) => {
                c.add_schema(name, encoding, &data);
            }
            Call::Channel(schema, topic) => {
                c.add_channel(schema, topic, "protobuf");
            }
            Call::Message(channel, sequence, t, data) => c
                .message(channel, sequence, t, t + 1, |buf| {
                    buf.extend_from_slice(&data);
                    Ok::<(), ()>(())
                })
                .unwrap()
                .unwrap(),
        });
        c.finish().unwrap()
    }

    fn theirs() -> Vec<u8> {
        let options = mcap::WriteOptions::new().compression(None).chunk_size(Some(CHUNK as u64)).profile("").library("koparka test");
        let mut w = options.create(Cursor::new(Vec::new())).unwrap();
        script(|call| match call {
            Call::Attach(name, media, data) => w
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: name.into(),
                    media_type: media.into(),
                    data: Cow::Owned(data),
                })
                .unwrap(),
            Call::Metadata(name, entries) => {
                w.write_metadata(&mcap::records::Metadata { name: name.into(), metadata: map(entries) }).unwrap()
            }
            Call::Schema(name, encoding, data) => {
                w.add_schema(name, encoding, &data).unwrap();
            }
            Call::Channel(schema, topic) => {
                w.add_channel(schema, topic, "protobuf", &BTreeMap::new()).unwrap();
            }
            Call::Message(channel, sequence, t, data) => {
                let header = mcap::records::MessageHeader { channel_id: channel, sequence, log_time: t, publish_time: t + 1 };
                w.write_to_known_channel(&header, &data).unwrap()
            }
        });
        w.finish().unwrap();
        w.into_inner().into_inner()
    }

    /// A sink that takes `room` bytes, fails once, then takes whatever comes again: a disk that
    /// was full for a moment.
    struct Full {
        room: usize,
        got: Vec<u8>,
        failed: bool,
    }

    impl Write for Full {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            let n = if self.failed { buf.len() } else { buf.len().min(self.room - self.got.len()) };
            if n == 0 {
                self.failed = true;
                return Err(io::Error::other("no room"));
            }
            self.got.extend_from_slice(&buf[..n]);
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    /// After a write fails partway (the sink took part of a chunk), every later call fails and
    /// nothing more reaches the sink, though it would take it: no chunk is written again after
    /// its torn start.
    #[test]
    fn after_a_failed_write_nothing_more_is_written() {
        let mut c = Container::new(Full { room: 3 * CHUNK, got: Vec::new(), failed: false }, "koparka test", Packing::None, CHUNK).unwrap();
        let schema = c.add_schema("s", "protobuf", b"x");
        let ch = c.add_channel(schema, "/t", "protobuf");
        let mut results = Vec::new();
        for i in 0..200u64 {
            results.push(
                c.message(ch, i as u32, i, i, |b| {
                    b.extend_from_slice(&[i as u8; 100]);
                    Ok::<(), ()>(())
                })
                .map(|r| r.unwrap()),
            );
        }
        let first = results.iter().position(|r| r.is_err()).expect("the sink fills");
        assert!(first > 20, "the first chunks were written: failed at message {first}");
        assert!(results[first..].iter().all(|r| r.is_err()), "every call after the first failure fails");
        assert!(c.metadata("m", &BTreeMap::new()).is_err());
        assert_eq!(c.out.sink.got.len(), 3 * CHUNK, "the sink got nothing after the failure");
        assert!(c.finish().is_err());
    }

    /// A message whose encoding fails leaves nothing, not even an empty chunk opened for it.
    #[test]
    fn a_message_that_fails_to_encode_leaves_nothing() {
        let mut c = Container::new(Vec::new(), "koparka test", Packing::Zstd(-7), CHUNK).unwrap();
        let schema = c.add_schema("s", "protobuf", b"x");
        let ch = c.add_channel(schema, "/t", "protobuf");
        c.message(ch, 1, 10, 10, |b| {
            b.push(1);
            Ok::<(), ()>(())
        })
        .unwrap()
        .unwrap();
        c.metadata("between", &BTreeMap::new()).unwrap();
        assert!(
            c.message(ch, 2, 20, 20, |b| {
                b.extend_from_slice(&[2; 50]);
                Err(())
            })
            .unwrap()
            .is_err()
        );
        let bytes = c.finish().unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let stats = summary.stats.unwrap();
        assert_eq!((stats.chunk_count, stats.message_count, stats.message_end_time), (1, 1, 10));
        assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 1);
    }

    /// Uncompressed, the file is the `mcap` crate's own to the byte: records, chunk boundaries,
    /// message indexes, CRCs, summary, offsets and footer.
    #[test]
    fn uncompressed_it_is_what_the_mcap_crate_writes_byte_for_byte() {
        let (a, b) = (ours(Packing::None), theirs());
        assert!(a.len() > 20 * CHUNK, "the script fills many chunks: {} bytes", a.len());
        assert_eq!(a.len(), b.len());
        let first = a.iter().zip(&b).position(|(x, y)| x != y);
        assert_eq!(first, None, "first difference at byte {first:?}");
    }

    /// Compressed, each chunk unpacks to exactly the uncompressed file's chunk, its CRC is that
    /// of what it unpacks to, the data section's and the summary's CRCs hold, and the `mcap`
    /// crate reads the same messages and summary from both.
    #[test]
    fn zstd_chunks_unpack_to_the_uncompressed_files_chunks_and_every_crc_holds() {
        let (packed, plain) = (ours(Packing::Zstd(-3)), ours(Packing::None));
        assert!(packed.len() < plain.len(), "{} < {}", packed.len(), plain.len());
        let chunks = |bytes: &[u8]| -> Vec<(mcap::records::ChunkHeader, Vec<u8>)> {
            mcap::read::LinearReader::new(bytes)
                .unwrap()
                .filter_map(|r| match r.unwrap() {
                    mcap::records::Record::Chunk { header, data } => Some((header, data.into_owned())),
                    _ => None,
                })
                .collect()
        };
        let (ca, cb) = (chunks(&packed), chunks(&plain));
        assert!(ca.len() > 10, "{} chunks", ca.len());
        assert_eq!(ca.len(), cb.len());
        for ((ha, da), (hb, db)) in ca.iter().zip(&cb) {
            assert_eq!(ha.compression, "zstd");
            let unpacked = zstd::bulk::decompress(da, ha.uncompressed_size as usize).unwrap();
            assert_eq!(&unpacked, db);
            assert_eq!(ha.uncompressed_crc, crc32fast::hash(&unpacked));
            assert_eq!(
                (ha.message_start_time, ha.message_end_time, ha.uncompressed_crc),
                (hb.message_start_time, hb.message_end_time, hb.uncompressed_crc)
            );
        }
        // The data section's CRC: every byte before the DataEnd record, which follows the last
        // record of the data section and precedes the summary.
        let summary = mcap::Summary::read(&packed).unwrap().unwrap();
        let footer = mcap::read::footer(&packed).unwrap();
        let data_end = footer.summary_start as usize - 13;
        assert_eq!(packed[data_end], op::DATA_END);
        assert_eq!(u32::from_le_bytes(packed[data_end + 9..data_end + 13].try_into().unwrap()), crc32fast::hash(&packed[..data_end]));
        let footer_at = packed.len() - 8 - 29;
        assert_eq!(footer.summary_crc, crc32fast::hash(&packed[footer.summary_start as usize..footer_at + 25]));
        let other = mcap::Summary::read(&plain).unwrap().unwrap();
        assert_eq!(summary.stats, other.stats);
        assert_eq!(summary.chunk_indexes.len(), ca.len());
        let messages = |bytes: &[u8]| -> Vec<(u16, u32, u64, Vec<u8>)> {
            mcap::MessageStream::new(bytes)
                .unwrap()
                .map(|m| {
                    let m = m.unwrap();
                    (m.channel.id, m.sequence, m.log_time, m.data.into_owned())
                })
                .collect()
        };
        let (ma, mb) = (messages(&packed), messages(&plain));
        assert_eq!(ma.len(), 901);
        assert_eq!(ma, mb);
        // Through the chunk indexes too, as a seeking reader goes.
        let mut through_index = 0;
        for index in &summary.chunk_indexes {
            for m in summary.stream_chunk(&packed, index).unwrap() {
                m.unwrap();
                through_index += 1;
            }
        }
        assert_eq!(through_index, 901);
    }
}
