//! The recorder: what a run hands it (states at the recording's interval, events), written to MCAP as it goes, in chunks (zstd, or uncompressed) written out as they fill, on a thread of its own.

use std::collections::BTreeMap;
use std::io::Write;
use std::sync::mpsc::{Receiver, Sender, SyncSender};

use foxglove::Encode;
use foxglove::schemas::log::Level;
use sha2::{Digest, Sha256};

use super::RecordError;
use super::container::{Container, Packing};
use super::foxglove as fx;
use super::messages::{EVENT_SCHEMA, EventMsg, STATE_SCHEMA, descriptor_set};
use koparka_model::{Model, RecordingCompression};
use koparka_sim::{
    Cadence, ImpactEvent, Observer, PHASE_POST_IMPACT, PHASE_PRE_IMPACT, PHASE_STEP, RecordedEvent, ReleaseEvent, Sample, StateRecord,
    SupportEvent, SupportEventKind,
};

/// `/tf` and the cylinders are written at most this often (1 kHz; every recorded state when the
/// states are sparser), and always at the states around an impact: far past any screen's rate,
/// and a tenth of the bytes of every state at the default interval.
pub const DISPLAY_INTERVAL_S: f64 = 1e-3;

/// How long an impact's marker stays in `/contacts` (simulation time): an impact is an instant,
/// shown long enough to be seen when the recording plays.
const IMPACT_MARKER_S: f64 = 0.005;

/// Chunks are written when they reach this size, so a killed run loses at most one chunk.
const CHUNK_BYTES: usize = 256 * 1024;

/// zstd's level for the chunks: one of its fast negative levels, which skip ahead through bytes
/// that do not repeat. A state is mostly its doubles' mantissas, which no level shrinks much:
/// at -7 a chunk takes zstd about 0.55 µs a state where -3 took 0.75 (the recorder's whole cost
/// 0.93 µs against 1.12, `cargo bench --bench record`) for 5 % more bytes (403 against 383 a
/// state), and level 1 more than twice as long for 11 % fewer. A test holds each chunk to
/// zstd's packing at this level.
const ZSTD_LEVEL: i32 = -7;

/// What the recording says about how it was made.
#[derive(Clone, Debug)]
pub struct RecordInfo {
    /// The scene file's path as given.
    pub scene_path: std::path::PathBuf,
    /// The scene file's text exactly as read: attached, and hashed into the metadata.
    pub scene_text: String,
    /// The `--set` arguments, in order.
    pub overrides: Vec<String>,
}

struct Channels {
    tf: u16,
    scene: u16,
    contacts: u16,
    state: u16,
    events: u16,
    log: u16,
}

/// What a recorder writes, handed on as it is written: the viewer follows a live run this way,
/// so what it shows is exactly what the file holds. Called on the recorder's thread.
pub trait Tap: Send {
    /// A state as written to `/state`, its obstacle gaps filled in.
    fn state(&mut self, s: &StateRecord);
    /// An event as written to `/events` (an impact's after the states either side of it).
    fn event(&mut self, e: &RecordedEvent);
}

/// One thing for the recorder to write, as the run handed it over.
// The large variant is the common one, a state; boxing it would allocate for every state.
#[allow(clippy::large_enum_variant)]
pub enum Note {
    /// A state to record, in its phase.
    State(Sample, u32),
    /// An impact, with the states just before and just after it.
    Impact(Box<(ImpactEvent, Sample, Sample)>),
    /// A holding contact let go.
    Release(ReleaseEvent),
    /// A support's lift-off or touch-down, or the machine tipping, with the state at its instant.
    Support(Box<(SupportEvent, Sample)>),
}

/// Notes go to the recorder's thread this many at a time, and at most this many batches wait:
/// one hand-over per 256 recorded states, and the run's memory stays flat however long it is.
const BATCH: usize = 256;
pub const BATCHES_IN_FLIGHT: usize = 4;

/// Where a [`Feed`] hands the notes it picks: in batches to the recorder's thread, or straight
/// to a reader on the run's thread ([`States`]).
pub trait Hand {
    /// Takes one note, in the run's order.
    fn note(&mut self, note: Note);
    /// The run is over: hand on whatever waits.
    fn flush(&mut self) {}
}

/// The run's side of the recorder: an observer on the simulation's thread that picks the states
/// to record (one per interval, the last, every event's) and hands them on, in batches to the
/// recorder so that encoding, compression and writing go on beside the stepping rather than
/// inside it, or straight to a [`States`]. One choice of states for both, so that a run read
/// without a file has exactly the states its recording holds.
pub struct Feed<H: Hand> {
    states: Cadence,
    hand: H,
}

impl<H: Hand> Feed<H> {
    /// Picks `model`'s states at its recording's interval and hands them to `hand`.
    pub fn new(model: &Model, hand: H) -> Self {
        Self { states: Cadence::new(model, model.output_interval_s()), hand }
    }

    /// Hands on what is waiting.
    pub fn flush(&mut self) {
        self.hand.flush();
    }

    /// Where the notes went.
    pub fn into_hand(mut self) -> H {
        self.hand.flush();
        self.hand
    }
}

impl<H: Hand> Observer for Feed<H> {
    fn wants(&self, t_s: f64) -> bool {
        self.states.due(t_s) || self.states.last(t_s)
    }

    fn sample(&mut self, s: &Sample) {
        if self.wants(s.t_s) {
            self.hand.note(Note::State(*s, PHASE_STEP));
            self.states.taken(s.t_s);
        }
    }

    fn impact(&mut self, e: &ImpactEvent, before: &Sample, after: &Sample) {
        self.hand.note(Note::Impact(Box::new((e.clone(), *before, *after))));
    }

    fn release(&mut self, e: &ReleaseEvent) {
        self.hand.note(Note::Release(e.clone()));
    }

    fn support(&mut self, e: &SupportEvent, at: &Sample) {
        self.hand.note(Note::Support(Box::new((e.clone(), *at))));
    }
}

/// Notes on their way to the recorder's thread, a batch at a time through a bounded channel.
pub struct Batches {
    batch: Vec<Note>,
    to_writer: SyncSender<Vec<Note>>,
    /// Batches the recorder is done with, to be filled again (nothing is allocated per batch).
    spare: Receiver<Vec<Note>>,
}

impl Batches {
    /// Batches sent through `to_writer`, taken back from `spare`.
    pub fn new(to_writer: SyncSender<Vec<Note>>, spare: Receiver<Vec<Note>>) -> Self {
        Self { batch: Vec::with_capacity(BATCH), to_writer, spare }
    }
}

impl Hand for Batches {
    fn note(&mut self, note: Note) {
        self.batch.push(note);
        if self.batch.len() >= BATCH {
            self.flush();
        }
    }

    /// Hands over what is waiting. A recorder that is gone (it only goes at the end) drops it.
    fn flush(&mut self) {
        if self.batch.is_empty() {
            return;
        }
        let next = self.spare.try_recv().unwrap_or_else(|_| Vec::with_capacity(BATCH));
        let _ = self.to_writer.send(std::mem::replace(&mut self.batch, next));
    }
}

/// The states a note records, in order, with their phases: a state its own; an impact's the
/// states just before and just after it; a support event's the state at its instant (tipping
/// has none of its own).
fn states_of(note: &Note, mut each: impl FnMut(&Sample, u32)) {
    match note {
        Note::State(s, phase) => each(s, *phase),
        Note::Impact(b) => {
            each(&b.1, PHASE_PRE_IMPACT);
            each(&b.2, PHASE_POST_IMPACT);
        }
        Note::Release(_) => {}
        Note::Support(b) => {
            if b.0.kind != SupportEventKind::Tipping {
                each(&b.1, PHASE_STEP);
            }
        }
    }
}

/// A sample as the recording's `/state` holds it: numbered by its step, its ledger's error taken
/// from the first state's total. One record, reused: its vectors allocate nothing once grown.
struct Records {
    dt_s: f64,
    initial_total_j: Option<f64>,
    record: StateRecord,
}

impl Records {
    fn new(model: &Model) -> Self {
        Self { dt_s: model.sim.dt_s, initial_total_j: None, record: StateRecord::default() }
    }

    fn make(&mut self, s: &Sample, phase: u32) -> &mut StateRecord {
        let initial = *self.initial_total_j.get_or_insert(s.ledger.total_j());
        self.record.set_from_sample(s, phase, self.dt_s, initial);
        &mut self.record
    }
}

/// A run's `/state` series without a file: each state a recording of the run would hold, made
/// as the recorder makes it (all but the obstacles' gaps, which only the file carries), handed
/// to `each` on the run's thread. Feed it through a [`Feed`]: `Feed::new(model, States::new(model, each))`.
pub struct States<F: FnMut(&StateRecord)> {
    records: Records,
    each: F,
}

impl<F: FnMut(&StateRecord)> States<F> {
    /// The states of a run of `model`, each handed to `each`.
    pub fn new(model: &Model, each: F) -> Self {
        Self { records: Records::new(model), each }
    }
}

impl<F: FnMut(&StateRecord)> Hand for States<F> {
    fn note(&mut self, note: Note) {
        let (records, each) = (&mut self.records, &mut self.each);
        states_of(&note, |s, phase| each(records.make(s, phase)));
    }
}

/// The writing side, on a thread of its own: encodes what it is handed, states and events, into
/// the MCAP container over `W` in the order handed over, and finishes the file.
pub struct Recorder<'m, W: Write> {
    model: &'m Model,
    tap: Option<&'m mut dyn Tap>,
    out: Container<W>,
    ch: Channels,
    sequence: u32,
    /// The first write error; later writes are skipped and `finish` reports it.
    error: Option<RecordError>,
    /// Each state's record, reused for every state.
    records: Records,
    /// `/tf`, the cylinders in `/scene` and the held contact are written this often.
    visual: Cadence,
    edge: koparka_sim::collision::Edge,
}

fn schema_of<T: Encode>() -> foxglove::Schema {
    T::get_schema().unwrap_or_else(|| foxglove::Schema::new("", "", Vec::new()))
}

impl<'m, W: Write> Recorder<'m, W> {
    /// Starts a recording: header, schemas, channels, the scene attached, metadata, and the static scene.
    pub fn new(model: &'m Model, info: &RecordInfo, sink: W) -> Result<Self, RecordError> {
        let packing = match model.recording_compression {
            RecordingCompression::None => Packing::None,
            RecordingCompression::Zstd => Packing::Zstd(ZSTD_LEVEL),
        };
        let library = format!("koparka {}", env!("CARGO_PKG_VERSION"));
        let mut out = Container::new(sink, &library, packing, CHUNK_BYTES).map_err(RecordError::Writing)?;
        let channel = |out: &mut Container<W>, topic: &str, schema: foxglove::Schema| {
            let id = out.add_schema(&schema.name, &schema.encoding, &schema.data);
            out.add_channel(id, topic, "protobuf")
        };
        let own = descriptor_set();
        out.attach(0, 0, &scene_name(info), super::SCENE_MEDIA_TYPE, info.scene_text.as_bytes()).map_err(RecordError::Writing)?;
        for f in &model.scene_files {
            let media_type = if f.name.to_ascii_lowercase().ends_with(".stl") { "model/stl" } else { "model/obj" };
            out.attach(0, 0, &f.name, media_type, &f.data).map_err(RecordError::Writing)?;
        }
        let interval_s = model.output_interval_s();
        out.metadata(super::METADATA_RUN, &run_metadata(model, info, interval_s)).map_err(RecordError::Writing)?;
        // Schemas and channels after the attachments and metadata: they open the first chunk,
        // which then also holds the first messages (written before, they made a chunk of their own
        // with no message in it).
        let ch = Channels {
            tf: channel(&mut out, "/tf", schema_of::<foxglove::schemas::FrameTransforms>()),
            scene: channel(&mut out, "/scene", schema_of::<foxglove::schemas::SceneUpdate>()),
            contacts: channel(&mut out, "/contacts", schema_of::<foxglove::schemas::SceneUpdate>()),
            state: channel(&mut out, "/state", foxglove::Schema::new(STATE_SCHEMA, "protobuf", own.clone())),
            events: channel(&mut out, "/events", foxglove::Schema::new(EVENT_SCHEMA, "protobuf", own)),
            log: channel(&mut out, "/log", schema_of::<foxglove::schemas::Log>()),
        };
        let mut rec = Self {
            model,
            tap: None,
            out,
            ch,
            sequence: 0,
            error: None,
            records: Records::new(model),
            visual: Cadence::new(model, interval_s.max(DISPLAY_INTERVAL_S)),
            edge: koparka_sim::collision::Edge::new(&model.machine),
        };
        rec.write(rec.ch.scene, 0.0, &fx::scene(model));
        Ok(rec)
    }

    /// Hands every state and event written from now on to `tap` too.
    pub fn tap(mut self, tap: &'m mut dyn Tap) -> Self {
        self.tap = Some(tap);
        self
    }

    fn write<T: Encode>(&mut self, channel: u16, t_s: f64, message: &T) {
        self.write_with(channel, t_s, |buf| message.encode(buf).map_err(|_| ()));
    }

    fn write_with(&mut self, channel: u16, t_s: f64, encode: impl FnOnce(&mut Vec<u8>) -> Result<(), ()>) {
        put(&mut self.out, &mut self.sequence, &mut self.error, channel, t_s, encode);
    }

    fn state(&mut self, s: &Sample, phase: u32) {
        let record = self.records.make(s, phase);
        // Each obstacle's gap at the recording's rate (the viewer plots it), from the same
        // collision layer the run used.
        let place = koparka_sim::collision::EdgePlace { middle_m: s.edge_m, axis: s.edge_axis };
        record.obstacle_gap_m.clear();
        record
            .obstacle_gap_m
            .extend(self.model.obstacles.iter().map(|o| self.edge.contact(&place, o).ok().flatten().map_or(f64::INFINITY, |c| c.gap_m)));
        let holding = s.holds > 0;
        if let Some(t) = self.tap.as_deref_mut() {
            t.state(record);
        }
        let record = &self.records.record;
        put(&mut self.out, &mut self.sequence, &mut self.error, self.ch.state, s.t_s, |buf| {
            super::convert::encode_state(record, buf);
            Ok(())
        });
        // What a 3D panel draws (frames, cylinders, the held contact) at the display rate, and at
        // every impact's two states: a replay needs no more, and it is most of a state's bytes.
        if phase == PHASE_STEP && !self.visual.due(s.t_s) {
            return;
        }
        self.visual.taken(s.t_s);
        // One forward kinematics for both the frames and the cylinders.
        let poses = self.model.machine.tree.poses(&s.coordinates()).unwrap_or_default();
        let model = self.model;
        put(&mut self.out, &mut self.sequence, &mut self.error, self.ch.tf, s.t_s, |buf| {
            fx::encode_transforms(model, s.t_s, &poses, buf);
            Ok(())
        });
        put(&mut self.out, &mut self.sequence, &mut self.error, self.ch.scene, s.t_s, |buf| {
            fx::encode_cylinders(model, s, &poses, buf);
            Ok(())
        });
        if holding {
            // Lives two display intervals: refreshed while the contact holds, it expires soon
            // after, and a release deletes it at once.
            self.write(self.ch.contacts, s.t_s, &fx::hold_marker(s, 2.0 * self.visual.interval_s()));
        }
    }

    fn event(&mut self, e: RecordedEvent) {
        let msg = EventMsg::from(&e);
        self.write_with(self.ch.events, e.t_s(), |buf| prost::Message::encode(&msg, buf).map_err(|_| ()));
        if let Some(t) = self.tap.as_deref_mut() {
            t.event(&e);
        }
    }

    /// Writes the summary and indexes and the run's outcome; the file is complete after this.
    pub fn finish(mut self, outcome: &str) -> Result<W, RecordError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let mut done = BTreeMap::new();
        done.insert("outcome".to_string(), outcome.to_string());
        self.out.metadata(super::METADATA_OUTCOME, &done).map_err(RecordError::Writing)?;
        self.out.finish().map_err(RecordError::Writing)
    }
}

/// Writes a message whose bytes `encode` appends, straight into the open chunk, numbered by
/// `sequence`; the first failure is kept in `error` and every later message skipped. The
/// recorder's fields one by one, so that `encode` may borrow the others (the state's record).
fn put<W: Write>(
    out: &mut Container<W>,
    sequence: &mut u32,
    error: &mut Option<RecordError>,
    channel: u16,
    t_s: f64,
    encode: impl FnOnce(&mut Vec<u8>) -> Result<(), ()>,
) {
    if error.is_some() {
        return;
    }
    let t = fx::time_ns(t_s);
    *sequence = sequence.wrapping_add(1);
    match out.message(channel, *sequence, t, t, encode) {
        Ok(Ok(())) => {}
        Ok(Err(())) => *error = Some(RecordError::Encode),
        Err(e) => *error = Some(RecordError::Writing(e)),
    }
}

fn scene_name(info: &RecordInfo) -> String {
    info.scene_path.file_name().map_or_else(|| "scene.toml".into(), |n| n.to_string_lossy().into_owned())
}

fn run_metadata(model: &Model, info: &RecordInfo, interval_s: f64) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    let hash = Sha256::digest(info.scene_text.as_bytes());
    let hex: String = hash.iter().map(|b| format!("{b:02x}")).collect();
    m.insert("program".into(), format!("koparka {}", env!("CARGO_PKG_VERSION")));
    m.insert("scene_file".into(), scene_name(info));
    m.insert("scene_path".into(), info.scene_path.display().to_string());
    m.insert("scene_sha256".into(), hex);
    m.insert("title".into(), model.title.clone());
    m.insert("integrator".into(), "rk4".into());
    m.insert("dt_s".into(), format!("{:e}", model.sim.dt_s));
    m.insert("duration_s".into(), format!("{}", model.sim.duration_s));
    m.insert("output_interval_s".into(), format!("{interval_s:e}"));
    m.insert("links".into(), model.machine.links.iter().map(|l| l.name.as_str()).collect::<Vec<_>>().join(","));
    // The graphics adapter belongs to the pictures, not to the run: the same run recorded on any
    // adapter is the same file. The overrides as a JSON array: any `--set` value survives as written.
    m.insert("overrides".into(), serde_json::to_string(&info.overrides).unwrap_or_else(|_| "[]".into()));
    m
}

impl<W: Write> Recorder<'_, W> {
    /// Writes what the run handed over: its states (the ones [`States`] makes too), then its event.
    pub fn note(&mut self, note: Note) {
        states_of(&note, |s, phase| self.state(s, phase));
        match note {
            Note::State(..) => {}
            Note::Impact(b) => self.impact(&b.0),
            Note::Release(e) => self.release(&e),
            Note::Support(b) => self.support(&b.0),
        }
    }

    /// Writes every batch the run hands over until it is done, handing each back to be filled again.
    pub fn drain(&mut self, batches: Receiver<Vec<Note>>, back: Sender<Vec<Note>>) {
        for mut batch in batches {
            for note in batch.drain(..) {
                self.note(note);
            }
            let _ = back.send(batch);
        }
    }

    /// An impact, after the states either side of it.
    fn impact(&mut self, e: &ImpactEvent) {
        let name = self.model.obstacles.get(e.obstacle).map_or_else(String::new, |o| o.name.clone());
        self.event(RecordedEvent::Impact { obstacle: name.clone(), event: e.clone() });
        self.write(self.ch.contacts, e.t_s, &fx::impact_marker(e, IMPACT_MARKER_S.max(5.0 * self.visual.interval_s())));
        let text = format!("impact {}", e.describe(&name));
        self.write(self.ch.log, e.t_s, &fx::log_line(e.t_s, Level::Info, text));
    }

    fn release(&mut self, e: &ReleaseEvent) {
        let name = self.model.obstacles.get(e.obstacle).map_or_else(String::new, |o| o.name.clone());
        self.event(RecordedEvent::Release { obstacle: name.clone(), event: e.clone() });
        self.write(self.ch.contacts, e.t_s, &fx::contact_gone(e.t_s));
        self.write(self.ch.log, e.t_s, &fx::log_line(e.t_s, Level::Info, format!("released from `{name}` at t = {:.9} s", e.t_s)));
    }

    /// A support event, after the state at its instant (where a support's force reaches zero, or starts).
    fn support(&mut self, e: &SupportEvent) {
        self.event(RecordedEvent::Support(e.clone()));
        let text = format!("{} of {} at t = {:.9} s", e.kind.name().replace('_', "-"), e.support, e.t_s);
        let level = if e.kind == SupportEventKind::Tipping { Level::Warning } else { Level::Info };
        self.write(self.ch.log, e.t_s, &fx::log_line(e.t_s, level, text));
    }
}
