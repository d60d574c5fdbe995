//! Recordings: round trip bit for bit, a survey and a stream that keep no state, byte-identical reruns, a killed run recovered, damaged files refused without panic, CSV export, seeking.

use std::path::Path;

use koparka_record::{self as record, Recording};
use koparka_sim::PHASE_STEP;
use koparka_testkit::*;

#[test]
fn a_recording_replays_the_simulated_states_bit_for_bit() {
    let path = tempdir("roundtrip").join("case_a.mcap");
    let seen = record("krajewski2012_case_a.toml", &["recording.interval_s=1e-5"], &path);
    let rec = Recording::open(&path).unwrap();
    assert!(rec.complete && rec.warning.is_none());
    // Every step is recorded at an interval of one step, plus the two states around the impact.
    assert_eq!(rec.states.len(), seen.0.len());
    assert_eq!(rec.states.len(), 10_001 + 2);
    for (r, s) in rec.states.iter().zip(&seen.0) {
        assert_eq!(r.t_s.to_bits(), s.t_s.to_bits());
        for i in 0..3 {
            assert_eq!(r.q_rad[i].to_bits(), s.q[i].to_bits());
            assert_eq!(r.qd_rad_per_s[i].to_bits(), s.qd[i].to_bits());
            assert_eq!(r.a_rad[i].to_bits(), s.a[i].to_bits());
            assert_eq!(r.cylinder_force_n[i].to_bits(), s.cylinders[i].force_n.to_bits());
        }
    }
    assert_eq!(rec.impacts(), seen.1, "impacts come back as simulated");
    let (name, text) = rec.scene().unwrap();
    assert_eq!(name, "krajewski2012_case_a.toml");
    assert_eq!(text.as_bytes(), std::fs::read(scenes_dir().join(name)).unwrap().as_slice(), "scene attached verbatim");
    // The model rebuilt from the recording replays into frames that follow the state.
    let model = rec.model().unwrap();
    let frames: Vec<_> = rec.frames(&model).collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), rec.states.len());
    let post = rec.states.iter().position(|s| s.phase == 2).unwrap();
    let contact = frames[post].contact.expect("the impact is drawn at its instant");
    assert!((contact.impulse_n_s - seen.1[0].impulse_n_s).abs() == 0.0);
    for (f, s) in frames.iter().zip(&rec.states) {
        // The frame's edge comes from the tree's forward kinematics, the recorded one from the run's: the same point.
        for k in 0..3 {
            assert!((f.edge.middle_m[k] - s.edge_m[k]).abs() < 1e-12, "{:?} vs {:?}", f.edge.middle_m, s.edge_m);
        }
        assert_eq!(f.links.len(), 3);
    }
}

#[test]
fn a_mesh_scene_carries_its_mesh_and_replays_away_from_it() {
    let dir = tempdir("mesh");
    let path = dir.join("trench.mcap");
    record("trench_wall_mesh.toml", &["recording.interval_s=1e-3"], &path);
    // Moved somewhere without the scenes folder, it still rebuilds its model from what it carries.
    let moved = dir.join("elsewhere.mcap");
    std::fs::rename(&path, &moved).unwrap();
    let rec = Recording::open(&moved).unwrap();
    let mesh = rec.attachments.iter().find(|a| a.name == "trench.obj").expect("the mesh is attached");
    assert_eq!(mesh.data, std::fs::read(scenes_dir().join("trench.obj")).unwrap());
    let model = rec.model().unwrap();
    assert_eq!(model.obstacles.len(), 1);
    assert!(model.obstacles[0].shape.as_trimesh().is_some());
}

#[test]
fn the_same_scene_and_options_give_identical_bytes() {
    let dir = tempdir("determinism");
    let sets = ["contact.strikes=all", "recording.interval_s=1e-4"];
    record("rock_push_all.toml", &sets, &dir.join("one.mcap"));
    record("rock_push_all.toml", &sets, &dir.join("two.mcap"));
    let (a, b) = (std::fs::read(dir.join("one.mcap")).unwrap(), std::fs::read(dir.join("two.mcap")).unwrap());
    assert!(a.len() > 10_000);
    assert!(a == b, "two runs differ");
}

#[test]
fn the_recording_interval_thins_steps_but_keeps_impacts() {
    let path = tempdir("interval").join("a.mcap");
    record("krajewski2012_case_a.toml", &["recording.interval_s=1e-3"], &path);
    let rec = Recording::open(&path).unwrap();
    let steps: Vec<_> = rec.states.iter().filter(|s| s.phase == PHASE_STEP).collect();
    assert_eq!(steps.len(), 101, "0, 1 ms, …, 100 ms");
    assert_eq!(rec.states.len(), 103, "and the states just before and after the impact");
    assert_eq!(rec.run_metadata("output_interval_s"), Some("1e-3"));
    assert_eq!(rec.overrides(), ["recording.interval_s=1e-3"]);
}

#[test]
fn a_survey_and_a_stream_read_what_open_reads_and_keep_no_state() {
    let path = tempdir("survey").join("a.mcap");
    // Several chunks (a state every step), so that a cut or a damaged one leaves others.
    record("krajewski2012_case_a.toml", &["simulation.duration_s=0.03", "recording.interval_s=1e-5"], &path);
    let (whole, survey) = (Recording::open(&path).unwrap(), Recording::survey(&path).unwrap());
    assert!(whole.complete && survey.complete);
    assert!(survey.states.is_empty() && whole.states.len() > 3000);
    assert_eq!(survey.state_count, whole.states.len());
    assert_eq!(whole.state_count, whole.states.len());
    assert_eq!(record::describe(&survey), record::describe(&whole));
    assert_eq!(survey.impacts().len(), 1);
    // Cut short, or with a chunk damaged, it says what open says.
    let good = std::fs::read(&path).unwrap();
    let dir = tempdir("survey-bad");
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x5a;
    for (name, bytes) in [("cut.mcap", &good[..good.len() * 2 / 3]), ("flipped.mcap", &flipped[..])] {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let (whole, survey) = (Recording::open(&p).unwrap(), Recording::survey(&p).unwrap());
        assert!(whole.warning.is_some(), "{name}");
        assert_eq!(survey.warning, whole.warning, "{name}");
        assert_eq!(survey.state_count, whole.states.len(), "{name}");
        assert_eq!(record::describe(&survey), record::describe(&whole), "{name}");
        assert_streams_as_open_reads(&p);
    }
    assert_streams_as_open_reads(&path);
}

/// A streamed read hands over the states a whole read keeps, in order, and says the same of the file.
fn assert_streams_as_open_reads(path: &Path) {
    let whole = Recording::open(path).unwrap();
    let mut handed = Vec::new();
    let streamed = Recording::stream_states(path, &mut |s| {
        handed.push(s.clone());
        true
    })
    .unwrap();
    assert!(streamed.states.is_empty());
    assert_eq!(handed, whole.states, "{}", path.display());
    assert_eq!((streamed.complete, &streamed.warning), (whole.complete, &whole.warning), "{}", path.display());
    // A reader that stops after a hundred states gets no more, and hears why.
    let mut n = 0;
    let stopped = Recording::stream_states(path, &mut |_| {
        n += 1;
        n < 100
    })
    .unwrap();
    assert_eq!(n, 100);
    assert!(stopped.warning.is_some_and(|w| w.contains("the reader stopped")));
}

#[test]
fn seeking_through_the_index_finds_the_state_at_a_time() {
    let path = tempdir("seek").join("a.mcap");
    record("krajewski2012_case_a.toml", &[], &path);
    let rec = Recording::open(&path).unwrap();
    for &t in &[0.0, 0.0123456, 0.05, 0.1] {
        let got = record::seek_state(&path, t).unwrap();
        let want = rec.states.iter().rev().find(|s| s.t_s <= t + 1e-12).unwrap();
        assert_eq!(&got, want, "at {t} s");
    }
}

#[test]
fn csv_export_has_named_columns_with_units_and_a_row_per_state() {
    let path = tempdir("csv").join("a.mcap");
    record("krajewski2012_case_a.toml", &["recording.interval_s=1e-3"], &path);
    let rec = Recording::open(&path).unwrap();
    let mut out = Vec::new();
    let rows = record::export::csv(&rec, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "t_s",
        "q1_rad",
        "q3_rad",
        "phidot1_rad_per_s",
        "phidot3_rad_per_s",
        "cyl_extension2_m",
        "cyl_force3_n",
        "kinetic_j",
        "ledger_error_j",
    ] {
        assert!(header.contains(&col), "no column {col}");
    }
    assert_eq!(rows, rec.states.len());
    assert_eq!(lines.clone().count(), rows);
    for line in lines {
        assert_eq!(line.split(',').count(), header.len());
    }
}

#[test]
fn damaged_files_are_answered_with_an_error_or_a_warning_never_a_panic() {
    let path = tempdir("damage").join("a.mcap");
    record("rock_push_all.toml", &["recording.interval_s=2e-3"], &path);
    let good = std::fs::read(&path).unwrap();
    let whole = Recording::from_bytes(&path, &good).unwrap();
    assert!(whole.complete);
    let mut answered = 0;
    let mut check = |bytes: &[u8]| {
        match Recording::from_bytes(&path, bytes) {
            Ok(r) => assert!(r.complete || r.warning.as_ref().is_some_and(|w| w.contains("byte")), "silent partial read"),
            Err(e) => assert!(e.to_string().contains("byte"), "{e}"),
        }
        answered += 1;
    };
    // Truncated at many offsets.
    for cut in (0..good.len()).step_by((good.len() / 300).max(1)) {
        check(&good[..cut]);
    }
    // Flipped bytes.
    for at in (0..good.len()).step_by((good.len() / 300).max(1)) {
        let mut b = good.clone();
        b[at] ^= 0x5a;
        check(&b);
    }
    // Absurd record lengths right after the magic, and at the first chunk.
    for off in [8usize, 8 + 9 + u64::from_le_bytes(good[9..17].try_into().unwrap()) as usize] {
        for len in [u64::MAX, u64::MAX / 2, good.len() as u64, 1 << 40] {
            let mut b = good.clone();
            b[off + 1..off + 9].copy_from_slice(&len.to_le_bytes());
            check(&b);
        }
    }
    check(b"not an mcap file at all");
    assert!(answered > 600);
    // Seeking in a cut file says there is no index, and does not panic.
    let cut = tempdir("damage-cut").join("cut.mcap");
    std::fs::write(&cut, &good[..good.len() / 2]).unwrap();
    assert!(record::seek_state(&cut, 0.01).unwrap_err().to_string().contains("incomplete"));
}

#[test]
fn the_committed_example_replays_and_matches_a_fresh_run() {
    let path = koparka_testkit::root().join("recordings/example_case_a.mcap");
    let rec = Recording::open(&path).unwrap();
    assert!(rec.complete);
    assert!(std::fs::metadata(&path).unwrap().len() < 400_000, "the example stays small");
    let model = rec.model().unwrap();
    assert_eq!(rec.frames(&model).count(), rec.states.len());
    // Made by `koparka run scenes/krajewski2012_case_a.toml --set recording.interval_s=2e-4`:
    // the same run today agrees with it (to round-off, so that harmless changes to the
    // arithmetic do not fail this; the bit-for-bit check is the round-trip test above).
    let fresh = tempdir("example").join("a.mcap");
    record("krajewski2012_case_a.toml", &["recording.interval_s=2e-4"], &fresh);
    let now = Recording::open(&fresh).unwrap();
    assert_eq!(now.states.len(), rec.states.len());
    for (a, b) in now.states.iter().zip(&rec.states) {
        for i in 0..3 {
            assert!((a.qd_rad_per_s[i] - b.qd_rad_per_s[i]).abs() < 1e-9, "t = {}", a.t_s);
        }
    }
}

#[test]
fn a_recording_made_before_the_kinematic_tree_opens_and_replays() {
    // The committed example as the planar program wrote it (K as x, y; a hand-written schema):
    // it opens, its scene rebuilds, and every frame the tree draws puts the edge where it was recorded.
    let path = koparka_testkit::root().join("tests/data/pre-tree_case_a.mcap");
    let rec = Recording::open(&path).unwrap();
    assert!(rec.complete);
    assert!(rec.states.iter().all(|s| s.edge_m.len() == 2), "the old layout");
    let model = rec.model().unwrap();
    let frames: Vec<_> = rec.frames(&model).collect::<Result<_, _>>().unwrap();
    assert_eq!(frames.len(), rec.states.len());
    assert!(frames.len() > 400);
    for (f, s) in frames.iter().zip(&rec.states) {
        assert_eq!(s.edge(), Some([s.edge_m[0], s.edge_m[1], 0.0]));
        for k in 0..2 {
            assert!((f.edge.middle_m[k] - s.edge_m[k]).abs() < 1e-12);
        }
    }
    assert_eq!(rec.impacts().len(), 1);
    // The CSV leaves its z empty rather than inventing one.
    let mut csv = Vec::new();
    record::export::csv(&rec, &mut csv).unwrap();
    let text = String::from_utf8(csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let z = header.iter().position(|h| *h == "edge_z_m").unwrap();
    assert!(text.lines().skip(1).all(|l| l.split(',').nth(z) == Some("")));
}

/// Every `/contacts` update in the file, in order, decoded with Foxglove's schema.
fn contact_updates(path: &Path) -> Vec<foxglove::schemas::SceneUpdate> {
    use prost::Message;
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let id = summary.channels.values().find(|c| c.topic == "/contacts").unwrap().id;
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .filter(|m| m.channel.id == id)
        .map(|m| foxglove::schemas::SceneUpdate::decode(&m.data[..]).unwrap())
        .collect()
}

#[test]
fn contact_markers_expire_and_a_release_deletes_them() {
    let path = tempdir("contacts").join("rock.mcap");
    record("rock_push_all.toml", &["recording.interval_s=1e-3"], &path);
    let updates = contact_updates(&path);
    let markers: Vec<_> = updates.iter().flat_map(|u| &u.entities).collect();
    assert!(markers.len() > 20, "strikes and a hold: {} markers", markers.len());
    for e in &markers {
        let life = e.lifetime.expect("every contact marker has a lifetime");
        assert!(life != foxglove::schemas::Duration::default(), "a lifetime of 0 would keep it for ever");
    }
    let deletions: Vec<_> = updates.iter().flat_map(|u| &u.deletions).collect();
    assert_eq!(deletions.len(), 1, "the one release deletes the held contact's marker");
    assert_eq!(deletions[0].id, markers[0].id);
}

#[test]
fn the_first_chunk_holds_messages_and_the_adapter_is_not_part_of_the_run() {
    let path = tempdir("chunks").join("case_a.mcap");
    record("krajewski2012_case_a.toml", &["recording.interval_s=1e-5"], &path);
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert!(summary.chunk_indexes.len() > 3);
    for c in &summary.chunk_indexes {
        assert!(!c.message_index_offsets.is_empty(), "a chunk without messages at byte {}", c.chunk_start_offset);
    }
    let rec = Recording::open(&path).unwrap();
    assert!(rec.run_metadata("renderer_adapter").is_none());
}

#[test]
fn any_override_set_accepts_replays_exactly() {
    // A value with a newline in it (TOML allows the line break before the number) and one with
    // characters a line-based store would split on.
    let sets = ["machine.links[2].mass_kg=\n1200", "title=\"a; b\\nc\""];
    let path = tempdir("overrides").join("case_a.mcap");
    let model = load("krajewski2012_case_a.toml", &sets);
    assert_eq!(model.machine.links[2].mass_kg, 1200.0);
    record::run_recorded(&model, &info_for("krajewski2012_case_a.toml", &sets), &path, &mut koparka_sim::NoObserver, None).unwrap();
    let rec = Recording::open(&path).unwrap();
    assert_eq!(rec.overrides(), sets.map(String::from).to_vec());
    let again = rec.model().unwrap();
    assert_eq!(again.machine.links[2].mass_kg, 1200.0);
    assert_eq!(again.title, "a; b\nc");
}

#[test]
fn chunks_are_compressed_as_the_scene_asks_and_read_back_alike() {
    let dir = tempdir("compression");
    let scene = "krajewski2012_case_a.toml";
    record(scene, &["recording.interval_s=1e-5", "recording.compression=none"], &dir.join("none.mcap"));
    record(scene, &["recording.interval_s=1e-5"], &dir.join("zstd.mcap"));
    let mut sizes = Vec::new();
    for (file, compression) in [("none.mcap", ""), ("zstd.mcap", "zstd")] {
        let bytes = std::fs::read(dir.join(file)).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 3, "{file}: several chunks");
        for c in &summary.chunk_indexes {
            assert_eq!(c.compression, compression, "{file}: the chunk at byte {}", c.chunk_start_offset);
        }
        sizes.push(bytes.len());
    }
    assert!((sizes[1] as f64) < 0.85 * sizes[0] as f64, "zstd makes it smaller: {sizes:?}");
    // At the recorder's level, −7 (the README's): each chunk is its records as zstd packs them
    // whole at −7, and compressed afresh at level 1 they come out smaller than the file's (which a
    // positive level would not).
    let bytes = std::fs::read(dir.join("zstd.mcap")).unwrap();
    let (mut chunks, mut ours, mut at_level_1) = (0, 0, 0);
    for record in mcap::read::LinearReader::new(&bytes).unwrap() {
        if let mcap::records::Record::Chunk { header, data } = record.unwrap() {
            let inner = zstd::bulk::decompress(&data, header.uncompressed_size as usize).unwrap();
            chunks += 1;
            ours += data.len();
            at_level_1 += zstd::bulk::compress(&inner, 1).unwrap().len();
            assert!(*data == zstd::bulk::compress(&inner, -7).unwrap()[..], "chunk {chunks} is zstd at level −7");
        }
    }
    assert!(chunks > 3, "{chunks} chunks");
    assert!(ours as f64 > 1.02 * at_level_1 as f64, "{ours} bytes of chunks, {at_level_1} at level 1");
    let (plain, packed) = (Recording::open(&dir.join("none.mcap")).unwrap(), Recording::open(&dir.join("zstd.mcap")).unwrap());
    assert!(plain.complete && packed.complete && plain.warning.is_none() && packed.warning.is_none());
    assert_eq!(plain.states.len(), 10_001 + 2);
    assert!(plain.states == packed.states, "the same states either way");
    // A compression it does not write: the key named, with the choices.
    let bad = koparka_scene::load(&scenes_dir().join(scene), &["recording.compression=lz4".parse().unwrap()]).unwrap_err().to_string();
    assert!(bad.contains("recording.compression") && bad.contains("lz4") && bad.contains("none") && bad.contains("zstd"), "{bad}");
}

#[test]
fn a_recording_carries_the_margins_to_tipping_and_the_tipping_event() {
    // The kick on tyres tips the machine over its left line (docs/model.md §10).
    let path = tempdir("tipping").join("kick.mcap");
    let sets = [
        "machine.undercarriage.supports=tyres",
        "machine.platform.swing_axis_m=[0, 0]",
        "simulation.duration_s=2",
        "recording.interval_s=1e-3",
    ];
    let seen = record("vujic2017_kick.toml", &sets, &path);
    let rec = Recording::open(&path).unwrap();
    // The first state as simulated: the static balance's margins and mass centre, bit for bit.
    let (r, b) = (&rec.states[0], seen.0[0].base.unwrap());
    assert_eq!(r.stability_margin_m, b.margins_m.to_vec());
    assert_eq!(r.mass_centre_m, b.mass_centre_m.to_vec());
    assert!(rec.states.iter().all(|s| s.stability_margin_m.len() == 4 && s.mass_centre_m.len() == 3));
    let tip = rec
        .events
        .iter()
        .find_map(|e| match e {
            koparka_sim::RecordedEvent::Support(s) if s.kind == koparka_sim::SupportEventKind::Tipping => Some(s.clone()),
            _ => None,
        })
        .expect("the tipping is recorded");
    assert_eq!(tip.support, "left");
    // Its instant's state is recorded too, on the line.
    let at = rec.states.iter().find(|s| s.t_s == tip.t_s).expect("the state at the tipping");
    assert!(at.stability_margin_m[2].abs() < 1e-9, "{:?}", at.stability_margin_m);
    // A frame of the end says it had tipped, from the recording's events.
    let model = rec.model().unwrap();
    let last = rec.states.len() - 1;
    let mut frame = koparka_record::frame::frame_at(&model, &rec.states, &[], last).unwrap().unwrap();
    frame.tipped = koparka_record::frame::tipped_by(&rec.events, frame.t_s);
    assert_eq!(frame.tipped, Some((tip.t_s, "left".to_string())));
    assert!(frame.base.unwrap().margins_m[2] < 0.0, "outside the left line at the end");
}
