//! Reading recordings back: record by record from the file, each length bounded by what the file holds and a limit before it is read; complete chunks recovered from a killed run, seeking by the chunk index.

use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::{ChunkHeader, Record};
use prost::Message;

use super::RecordError;
use super::messages::{EventMsg, STATE_SCHEMA, StateMsg};
use koparka_sim::{RecordedEvent, StateRecord};

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

/// A chunk may not claim to unpack to more than this (a hostile length would otherwise be an allocation).
const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// A recording's channel and how many messages it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelInfo {
    pub topic: String,
    pub schema: String,
    pub messages: u64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AttachmentInfo {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
}

/// A recording read back.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    pub path: PathBuf,
    /// The file ends with its footer and magic: the run finished writing it.
    pub complete: bool,
    /// What is wrong with an incomplete or damaged file, with the byte offset; what came before is kept.
    pub warning: Option<String>,
    pub attachments: Vec<AttachmentInfo>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// `/state` messages in file order, with their log times.
    pub states: Vec<StateRecord>,
    pub events: Vec<RecordedEvent>,
    /// Earliest and latest message log times, ns.
    pub time_range_ns: Option<(u64, u64)>,
    /// Chunks whose bytes are damaged (a bad checksum, data that does not unpack) although their
    /// record is whole: each skipped, with its byte offset and what is wrong; every other chunk
    /// is read.
    pub damaged: Vec<String>,
    /// `/state` messages read and decoded, whether kept in `states` or not ([`Recording::survey`]).
    pub state_count: usize,
}

/// Where a streamed read hands each state; `false` stops the read.
type EachState<'a> = &'a mut dyn FnMut(&StateRecord) -> bool;

/// Reading stopped: where, and why.
struct Stop {
    offset: u64,
    what: String,
}

/// No one record may be longer than this: koparka's chunks are far smaller, and an attachment
/// (the scene, a mesh) is within the scene's limits. A length past it, or past the end of the
/// file, is refused before anything is allocated for it.
const MAX_RECORD_BYTES: u64 = MAX_CHUNK_BYTES;

// A recording carries each mesh whole, as one attachment record.
const _: () = assert!(koparka_scene::MESH_LIMIT.bytes + (1 << 20) < MAX_RECORD_BYTES);
const _: () = assert!(koparka_scene::SCENE_LIMIT.bytes + (1 << 20) < MAX_RECORD_BYTES);

/// Fills `buf` from `src` as far as it goes: the bytes read, fewer than asked only at the end.
fn fill(src: &mut dyn Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match src.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

impl Recording {
    /// Reads `path` record by record, each bounded before it is read: never more than the
    /// file holds (its size when opened), never one record over `MAX_RECORD_BYTES`; a pipe
    /// or a device that is not an MCAP file is refused at its first bytes. A damaged or cut
    /// file is an error only if nothing at all can be read from it; otherwise
    /// [`Recording::warning`] says where reading stopped.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        Self::open_with(path, None)
    }

    /// [`Recording::open`] without keeping the states: every record is read, checked and
    /// decoded as there (so completeness, damage and warnings are the same), but `states` is
    /// empty at the end and `state_count` counts them, so the memory it takes is a chunk's and a
    /// file's metadata, whatever the run's length (`koparka info`: 225 MB for a 100 s recording
    /// kept whole). A stream whose reader keeps nothing.
    pub fn survey(path: &Path) -> Result<Self, RecordError> {
        Self::stream_states(path, &mut |_| true)
    }

    /// [`Recording::survey`] that hands each state to `each`, in file order, once the chunk it
    /// is in has been read whole and found sound (a damaged chunk's states are never handed
    /// over): a recording of any length goes through a chunk's memory (`koparka export`).
    /// `each` returns `false` to stop; the recording is then as far as it went, with a warning.
    pub fn stream_states(path: &Path, each: &mut dyn FnMut(&StateRecord) -> bool) -> Result<Self, RecordError> {
        Self::open_with(path, Some(each))
    }

    /// Every state kept, or (`each`) handed over chunk by chunk.
    fn open_with(path: &Path, each: Option<EachState<'_>>) -> Result<Self, RecordError> {
        let io = |source| RecordError::Read { path: path.to_path_buf(), source };
        let opened = koparka_model::input::open(path, "a recording (an .mcap file)").map_err(io)?;
        let size = opened.size;
        // A file still being written is read as far as it went when opened.
        let mut src = std::io::BufReader::with_capacity(1 << 16, opened.file.take(size.unwrap_or(u64::MAX)));
        // A finished file repeats its channels in its summary: known from the start, a damaged
        // first chunk (where they are declared) costs only its own messages, not every later one's.
        let known = if size.is_some() { summary(path).map(|s| s.channels).unwrap_or_default() } else { Vec::new() };
        Self::read_from(path, &mut src, size, &known, each)
    }

    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, RecordError> {
        Self::read_from(path, &mut &bytes[..], Some(bytes.len() as u64), &[], None)
    }

    /// Reads records from `src`, `size` bytes long where that is known.
    fn read_from(
        path: &Path,
        src: &mut dyn Read,
        size: Option<u64>,
        known: &[(u16, String, String)],
        mut each: Option<EachState<'_>>,
    ) -> Result<Self, RecordError> {
        let io = |source| RecordError::Read { path: path.to_path_buf(), source };
        let bad = |offset: u64, what: String| RecordError::Damaged { path: path.to_path_buf(), offset, what };
        let mut magic = [0u8; MAGIC.len()];
        if fill(src, &mut magic).map_err(io)? < MAGIC.len() || &magic != MAGIC {
            return Err(bad(0, "not an MCAP file (it does not start with the MCAP magic bytes): give a recording koparka wrote".into()));
        }
        let mut rec = Recording { path: path.to_path_buf(), ..Default::default() };
        for (id, topic, schema) in known {
            rec.channels.insert(*id, ChannelInfo { topic: topic.clone(), schema: schema.clone(), messages: 0 });
        }
        let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
        let mut off = MAGIC.len() as u64;
        let mut body = Vec::new();
        let cut =
            |remain: u64| format!("a record is cut off ({remain} bytes remain): the run that wrote it did not finish, or the file was cut");
        let stop = loop {
            let mut head = [0u8; 9];
            let got = fill(src, &mut head).map_err(io)?;
            if got == 0 {
                break Some(Stop { offset: off, what: "the file ends without a footer: the run that wrote it did not finish".into() });
            }
            if got < head.len() {
                break Some(Stop { offset: off, what: cut(got as u64) });
            }
            let op = head[0];
            let len = u64::from_le_bytes([head[1], head[2], head[3], head[4], head[5], head[6], head[7], head[8]]);
            if let Some(remain) = size.map(|s| s.saturating_sub(off + 9))
                && len > remain
            {
                break Some(Stop { offset: off, what: cut(remain + 9) });
            }
            if len > MAX_RECORD_BYTES {
                let limit = koparka_model::input::limit_words(MAX_RECORD_BYTES);
                break Some(Stop { offset: off, what: format!("a record claims {len} bytes, more than the {limit} limit on one record") });
            }
            body.clear();
            // Room for the record where the file is known to hold it; otherwise it grows as it is read.
            body.reserve(if size.is_some() { len as usize } else { 0 });
            let read = (&mut *src).take(len).read_to_end(&mut body).map_err(io)?;
            if (read as u64) < len {
                break Some(Stop { offset: off, what: cut(read as u64 + 9) });
            }
            let next = off + 9 + len;
            let record = match mcap::parse_record(op, &body) {
                Ok(r) => r,
                Err(e) => {
                    break Some(Stop { offset: off, what: format!("unreadable record (opcode {op:#04x}): {e}") });
                }
            };
            match record {
                Record::Footer(_) => {
                    // The closing magic, and then the end of the file.
                    let mut tail = [0u8; MAGIC.len() + 1];
                    if fill(src, &mut tail).map_err(io)? == MAGIC.len() && &tail[..MAGIC.len()] == MAGIC {
                        break None;
                    }
                    break Some(Stop { offset: next, what: "the footer is not followed by the closing magic bytes".into() });
                }
                Record::Chunk { header, data } => {
                    // The record's length was whole, so the file goes on after it: a chunk whose
                    // inside is damaged costs its own messages only. What it had added before the
                    // damage was found is taken back, so that no half chunk is kept.
                    let (states, count, events) = (rec.states.len(), rec.state_count, rec.events.len());
                    if let Err(what) = rec.read_chunk(header, &data, &mut schemas) {
                        rec.states.truncate(states);
                        rec.state_count = count;
                        rec.events.truncate(events);
                        rec.damaged.push(format!("the chunk at byte {off} is damaged and skipped: {what}"));
                    }
                }
                other => {
                    if let Err(what) = rec.take(other, &mut schemas) {
                        break Some(Stop { offset: off, what });
                    }
                }
            }
            off = next;
            // A whole record read (a chunk, or a message outside any): its states go to the reader.
            if let Some(each) = &mut each {
                let mut states = std::mem::take(&mut rec.states);
                let go_on = states.iter().all(each);
                states.clear();
                rec.states = states;
                if !go_on {
                    break Some(Stop { offset: off, what: "the reader stopped here".into() });
                }
            }
        };
        let damaged =
            (!rec.damaged.is_empty()).then(|| format!("{}: {}; every other chunk is read", path.display(), rec.damaged.join("; ")));
        match stop {
            None => {
                rec.complete = true;
                rec.warning = damaged;
            }
            Some(s) if rec.channels.is_empty() && rec.state_count == 0 => {
                return Err(bad(s.offset, s.what));
            }
            Some(s) => {
                let kept = format!("{} states and {} events before it are kept", rec.state_count, rec.events.len());
                let also = damaged.map_or(String::new(), |d| format!(" (before it, {d})"));
                rec.warning = Some(format!("{}: incomplete at byte {}: {}; {kept}{also}", path.display(), s.offset, s.what));
            }
        }
        Ok(rec)
    }

    fn read_chunk(&mut self, header: ChunkHeader, data: &[u8], schemas: &mut BTreeMap<u16, String>) -> Result<(), String> {
        let inner = unpack(&header, data)?;
        let mut off = 0;
        while off < inner.len() {
            let (op, body, next) =
                frame(&inner, off).ok_or_else(|| format!("a record inside the chunk is cut off at {off} of {}", inner.len()))?;
            let record = mcap::parse_record(op, body).map_err(|e| format!("unreadable record inside the chunk: {e}"))?;
            self.take(record, schemas)?;
            off = next;
        }
        Ok(())
    }

    fn take(&mut self, record: Record<'_>, schemas: &mut BTreeMap<u16, String>) -> Result<(), String> {
        match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels.entry(c.id).or_insert(ChannelInfo { topic: c.topic, schema, messages: 0 });
            }
            Record::Message { header, data } => {
                let Some(ch) = self.channels.get_mut(&header.channel_id) else {
                    return Err(format!("a message on channel {} that was never declared", header.channel_id));
                };
                ch.messages += 1;
                let t = header.log_time;
                self.time_range_ns = Some(self.time_range_ns.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                match ch.topic.as_str() {
                    "/state" if ch.schema == STATE_SCHEMA => {
                        self.states.push(StateMsg::decode(&data[..]).map_err(|e| format!("a /state message does not decode: {e}"))?.into());
                        self.state_count += 1;
                    }
                    "/events" => {
                        let m = EventMsg::decode(&data[..]).map_err(|e| format!("an /events message does not decode: {e}"))?;
                        self.events.extend(super::convert::recorded_event(m));
                    }
                    _ => {}
                }
            }
            Record::Attachment { header, data, .. } => {
                self.attachments.push(AttachmentInfo { name: header.name, media_type: header.media_type, data: data.into_owned() })
            }
            Record::Metadata(m) => {
                self.metadata.insert(m.name, m.metadata);
            }
            _ => {}
        }
        Ok(())
    }

    /// The scene the run was made from, as attached.
    pub fn scene(&self) -> Option<(&str, &str)> {
        self.attachments
            .iter()
            .find(|a| a.media_type == super::SCENE_MEDIA_TYPE)
            .and_then(|a| std::str::from_utf8(&a.data).ok().map(|t| (a.name.as_str(), t)))
    }

    pub fn run_metadata(&self, key: &str) -> Option<&str> {
        self.metadata.get(super::METADATA_RUN).and_then(|m| m.get(key)).map(String::as_str)
    }
}

/// A chunk's records, unpacked into at most the size it declares (itself bounded) and checked against its CRC.
fn unpack(header: &ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    let size = header.uncompressed_size;
    if size > MAX_CHUNK_BYTES {
        return Err(format!("a chunk claims {size} bytes unpacked, more than the {MAX_CHUNK_BYTES} a recording's chunk may hold"));
    }
    let inner = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size as usize).map_err(|e| format!("a chunk does not unpack: {e}"))?,
        other => {
            return Err(format!("chunks compressed with `{other}` are not read here (koparka writes them uncompressed or with zstd)"));
        }
    };
    if inner.len() as u64 != size {
        return Err(format!("a chunk unpacks to {} bytes but declares {size}", inner.len()));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(&inner) != header.uncompressed_crc {
        return Err("a chunk's contents do not match its CRC".into());
    }
    Ok(inner)
}

/// The record at `off`: its opcode, body, and where the next one starts; `None` if it runs past the end.
fn frame(bytes: &[u8], off: usize) -> Option<(u8, &[u8], usize)> {
    let head = bytes.get(off..off.checked_add(9)?)?;
    let len = u64::from_le_bytes(head[1..9].try_into().ok()?);
    let start = off + 9;
    let end = start.checked_add(usize::try_from(len).ok()?)?;
    Some((head[0], bytes.get(start..end)?, end))
}

/// A complete file's summary section: where its chunks, attachments and metadata are.
struct Summary {
    file: std::fs::File,
    start: u64,
    chunks: Vec<mcap::records::ChunkIndex>,
    attachments: Vec<mcap::records::AttachmentIndex>,
    metadata: Vec<mcap::records::MetadataIndex>,
    state_channel: Option<u16>,
    /// Every channel the summary declares: id, topic, schema name.
    channels: Vec<(u16, String, String)>,
}

/// Reads the footer and the summary section it points to, and nothing else.
fn summary(path: &Path) -> Result<Summary, RecordError> {
    let io = |source| RecordError::Read { path: path.to_path_buf(), source };
    let bad = |offset: u64, what: &str| RecordError::Damaged { path: path.to_path_buf(), offset, what: what.to_string() };
    // Seeking through the index needs a regular file: a pipe or a device is refused by name.
    let mut f = koparka_model::input::open_regular(path, "a recording (an .mcap file)").map_err(io)?.file;
    let len = f.seek(SeekFrom::End(0)).map_err(io)?;
    // Footer record (1 + 8 + 20 bytes) and the closing magic.
    let tail_len = 29 + 8;
    if len < (8 + tail_len) as u64 {
        return Err(bad(0, "too short to hold a footer"));
    }
    let mut tail = vec![0u8; tail_len];
    f.seek(SeekFrom::Start(len - tail_len as u64)).map_err(io)?;
    f.read_exact(&mut tail).map_err(io)?;
    if &tail[29..] != MAGIC || tail[0] != mcap::records::op::FOOTER {
        return Err(bad(len - tail_len as u64, "no footer: the file is incomplete, so it has no index to seek with"));
    }
    let summary_start = u64::from_le_bytes(tail[9..17].try_into().unwrap_or_default());
    let summary_end = len - tail_len as u64;
    if summary_start == 0 || summary_start > summary_end {
        return Err(bad(summary_end, "the footer points to no summary section"));
    }
    if summary_end - summary_start > MAX_RECORD_BYTES {
        let limit = koparka_model::input::limit_words(MAX_RECORD_BYTES);
        return Err(bad(summary_start, &format!("the summary section is larger than the {limit} limit on an index")));
    }
    let mut bytes = vec![0u8; (summary_end - summary_start) as usize];
    f.seek(SeekFrom::Start(summary_start)).map_err(io)?;
    f.read_exact(&mut bytes).map_err(io)?;
    let mut out = Summary {
        file: f,
        start: summary_start,
        chunks: Vec::new(),
        attachments: Vec::new(),
        metadata: Vec::new(),
        state_channel: None,
        channels: Vec::new(),
    };
    let mut schema_names = BTreeMap::new();
    let mut off = 0;
    while let Some((op, body, next)) = frame(&bytes, off) {
        match mcap::parse_record(op, body) {
            Ok(Record::ChunkIndex(ci)) => out.chunks.push(ci),
            Ok(Record::AttachmentIndex(a)) => out.attachments.push(a),
            Ok(Record::MetadataIndex(m)) => out.metadata.push(m),
            Ok(Record::Schema { header, .. }) => {
                schema_names.insert(header.id, header.name);
            }
            Ok(Record::Channel(c)) => {
                let schema = schema_names.get(&c.schema_id).cloned().unwrap_or_default();
                if c.topic == "/state" && schema == STATE_SCHEMA {
                    out.state_channel = Some(c.id);
                }
                out.channels.push((c.id, c.topic, schema));
            }
            Ok(_) => {}
            Err(e) => {
                return Err(bad(summary_start + off as u64, &format!("unreadable summary record: {e}")));
            }
        }
        off = next;
    }
    Ok(out)
}

impl Summary {
    /// The one record at `offset`, `length` bytes long, inside the data section.
    fn record_at(&mut self, path: &Path, offset: u64, length: u64) -> Result<Vec<u8>, RecordError> {
        let bad = |what: &str| RecordError::Damaged { path: path.to_path_buf(), offset, what: what.to_string() };
        if length > MAX_CHUNK_BYTES || offset.saturating_add(length) > self.start {
            return Err(bad("the index points outside the data section"));
        }
        let mut buf = vec![0u8; length as usize];
        self.file.seek(SeekFrom::Start(offset)).map_err(|source| RecordError::Read { path: path.to_path_buf(), source })?;
        self.file.read_exact(&mut buf).map_err(|source| RecordError::Read { path: path.to_path_buf(), source })?;
        Ok(buf)
    }
}

/// A complete recording's scene, attachments, metadata and first state, read through its
/// summary section's indexes without reading its chunks of states: a file of any size opens at
/// once. Its `states` hold that first state only, and `complete` is false until the whole file is read.
pub fn preview(path: &Path) -> Result<Recording, RecordError> {
    let mut sum = summary(path)?;
    let mut rec = Recording { path: path.to_path_buf(), ..Default::default() };
    for a in std::mem::take(&mut sum.attachments) {
        let bytes = sum.record_at(path, a.offset, a.length)?;
        if let Some((op, body, _)) = frame(&bytes, 0)
            && let Ok(Record::Attachment { header, data, .. }) = mcap::parse_record(op, body)
        {
            rec.attachments.push(AttachmentInfo { name: header.name, media_type: header.media_type, data: data.into_owned() });
        }
    }
    for m in std::mem::take(&mut sum.metadata) {
        let bytes = sum.record_at(path, m.offset, m.length)?;
        if let Some((op, body, _)) = frame(&bytes, 0)
            && let Ok(Record::Metadata(m)) = mcap::parse_record(op, body)
        {
            rec.metadata.insert(m.name, m.metadata);
        }
    }
    rec.states.push(state_from(path, &mut sum, 0.0)?);
    rec.state_count = rec.states.len();
    Ok(rec)
}

/// The last `/state` at or before `t_s`, found through the summary's chunk index: only the
/// footer, the summary section and one chunk are read from the file.
pub fn seek_state(path: &Path, t_s: f64) -> Result<StateRecord, RecordError> {
    state_from(path, &mut summary(path)?, t_s)
}

fn state_from(path: &Path, sum: &mut Summary, t_s: f64) -> Result<StateRecord, RecordError> {
    let bad = |offset: u64, what: &str| RecordError::Damaged { path: path.to_path_buf(), offset, what: what.to_string() };
    let summary_start = sum.start;
    let (chunks, state_channel) = (&sum.chunks, sum.state_channel);
    let channel = state_channel.ok_or_else(|| bad(summary_start, "no /state channel in the summary"))?;
    let t = super::foxglove::time_ns(t_s);
    // The last chunk that starts at or before t (chunks hold messages in time order).
    let ci = chunks
        .iter()
        .filter(|c| c.message_start_time <= t && c.message_index_offsets.contains_key(&channel))
        .max_by_key(|c| c.message_start_time)
        .ok_or_else(|| bad(summary_start, "no /state message at or before that time"))?;
    let (start, length) = (ci.chunk_start_offset, ci.chunk_length);
    let chunk = sum.record_at(path, start, length)?;
    let (op, body, _) = frame(&chunk, 0).ok_or_else(|| bad(start, "the indexed chunk is cut off"))?;
    let Ok(Record::Chunk { header, data }) = mcap::parse_record(op, body) else {
        return Err(bad(start, "the index points at something other than a chunk"));
    };
    let inner = unpack(&header, &data).map_err(|e| bad(start, &e))?;
    let mut best = None;
    let mut off = 0;
    while let Some((op, body, next)) = frame(&inner, off) {
        if let Ok(Record::Message { header, data }) = mcap::parse_record(op, body)
            && header.channel_id == channel
            && header.log_time <= t
        {
            best = Some(StateMsg::decode(&data[..]).map_err(|e| bad(start, &format!("a /state message does not decode: {e}")))?.into());
        }
        off = next;
    }
    best.ok_or_else(|| bad(start, "no /state message at or before that time"))
}
