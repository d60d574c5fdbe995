//! The renderer: shaders validate through naga, the geometry lands where the camera maths says, and pictures of any size come back whole.

use koparka_record::frame::Frame;
use koparka_record::style;
use koparka_render::camera::Camera;
use koparka_render::meshes::{self, Mesh};
use koparka_render::{self as render, Renderer};
use koparka_sim::{ImpactEvent, Observer, Sample};
use koparka_sim::{PHASE_POST_IMPACT, StateRecord};
use koparka_testkit::*;
use parry3d_f64::glamx::glam::Vec3;

#[test]
fn every_shader_parses_and_validates() {
    let dir = koparka_testkit::root().join("shaders");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|e| e != "wgsl") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        let module = naga::front::wgsl::parse_str(&text).unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&text)));
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
        checked += 1;
    }
    assert!(checked >= 1, "no .wgsl files in {}", dir.display());
    assert_eq!(render::MESH_WGSL, std::fs::read_to_string(dir.join("mesh.wgsl")).unwrap());
}

/// Case a just after its impact, as a frame.
fn impact_frame() -> (koparka_model::Model, Frame) {
    let (model, state, event) = impact_state();
    let frame = Frame::from_state(&model, &state, Some(&event)).unwrap();
    (model, frame)
}

/// Case a's recorded state just after its impact, and the impact.
fn impact_state() -> (koparka_model::Model, StateRecord, ImpactEvent) {
    struct After(Option<(StateRecord, ImpactEvent)>, Option<f64>);
    impl Observer for After {
        fn sample(&mut self, s: &Sample) {
            self.1.get_or_insert(s.ledger.total_j());
        }
        fn impact(&mut self, e: &ImpactEvent, _: &Sample, after: &Sample) {
            self.0.get_or_insert((StateRecord::from_sample(after, PHASE_POST_IMPACT, 1e-5, self.1.unwrap_or(0.0)), e.clone()));
        }
    }
    let model = load("krajewski2012_case_a.toml", &["simulation.duration_s=0.01"]);
    let mut after = After(None, None);
    koparka_sim::run(&model, &mut after).unwrap();
    let (state, event) = after.0.unwrap();
    (model, state, event)
}

#[test]
fn the_side_camera_puts_the_contact_where_its_maths_says_and_frames_the_machine() {
    let (_, frame) = impact_frame();
    let (w, h) = (1280, 720);
    let cam = Camera::new(koparka_model::View::Side, &frame, w, h);
    let c = frame.contact.expect("contact drawn at the impact");
    let px = cam.project(Vec3::new(c.point_m[0] as f32, c.point_m[1] as f32, 0.0), w, h);
    // Orthographic along z: x and y map linearly from the framed rectangle onto the picture.
    let expect_x = ((c.point_m[0] - cam.min[0]) / (cam.max[0] - cam.min[0])) as f32 * w as f32;
    let expect_y = ((cam.max[1] - c.point_m[1]) / (cam.max[1] - cam.min[1])) as f32 * h as f32;
    assert!((px[0] - expect_x).abs() < 0.5 && (px[1] - expect_y).abs() < 0.5, "{px:?} vs ({expect_x}, {expect_y})");
    // z does not move a point in the side view.
    let pz = cam.project(Vec3::new(c.point_m[0] as f32, c.point_m[1] as f32, 0.7), w, h);
    assert!((pz[0] - px[0]).abs() < 1e-3 && (pz[1] - px[1]).abs() < 1e-3);
    // Every pin and the edge are inside the picture, and the aspect ratio is the picture's.
    for l in &frame.links {
        let o = l.origin();
        let p = cam.project(Vec3::new(o[0] as f32, o[1] as f32, o[2] as f32), w, h);
        assert!(p[0] > 0.0 && p[0] < w as f32 && p[1] > 0.0 && p[1] < h as f32, "{} at {p:?}", l.name);
    }
    let ratio = (cam.max[0] - cam.min[0]) / (cam.max[1] - cam.min[1]);
    assert!((ratio - w as f64 / h as f64).abs() < 1e-9);
}

#[test]
fn the_impulse_arrow_points_along_the_normal_and_scales_with_the_impulse() {
    let mut m = Mesh::default();
    let n = Vec3::new(0.2, -0.98, 0.0).normalize();
    m.arrow(Vec3::ZERO, n, 1.5, 0.03, style::CONTACT);
    let tip = m.vertices.iter().map(|v| Vec3::from_array(v.position)).max_by(|a, b| a.dot(n).total_cmp(&b.dot(n))).unwrap();
    assert!((tip - n * 1.5).length() < 1e-5, "tip at {tip}");
    // In the scene, the arrow's length is the impulse over IMPULSE_PER_M.
    let (model, frame) = impact_frame();
    let c = frame.contact.unwrap();
    let scene = meshes::scene(&model, &frame, &meshes::Layers::default());
    let p = Vec3::new(c.point_m[0] as f32, c.point_m[1] as f32, c.point_m[2] as f32);
    let dir = Vec3::new(c.normal[0] as f32, c.normal[1] as f32, c.normal[2] as f32);
    let green: Vec<Vec3> = scene.vertices.iter().filter(|v| v.color == style::CONTACT).map(|v| Vec3::from_array(v.position)).collect();
    let reach = green.iter().map(|q| (*q - p).dot(dir)).fold(f32::MIN, f32::max);
    let want = (c.impulse_n_s / style::IMPULSE_PER_M).clamp(0.3, 4.0) as f32;
    assert_eq!(style::arrow_length(c.impulse_n_s, c.force_n) as f32, want);
    assert!((reach - want).abs() < 1e-3, "arrow reaches {reach} m, impulse says {want} m");
}

#[test]
fn an_edge_inside_an_obstacle_is_marked_and_said() {
    let (mut model, state, event) = impact_state();
    let at_impact = Frame::from_state(&model, &state, Some(&event)).unwrap();
    assert!(at_impact.penetration.is_none(), "at the located impact the edge is on the face");
    // The same state with the face moved 3 mm through the edge, along its normal.
    let n = event.normal;
    let face = &mut model.obstacles[0].pose;
    face.translation += parry3d_f64::glamx::DVec3::from_array(n) * 0.003;
    let frame = Frame::from_state(&model, &state, Some(&event)).unwrap();
    let p = frame.penetration.clone().expect("the edge is inside");
    assert_eq!(p.obstacle, "face");
    assert!((p.depth_m - 0.003).abs() < 1e-6, "{}", p.depth_m);
    let lines = koparka_render::caption(&model, &frame, None);
    assert!(lines.iter().any(|l| l.contains("PENETRATION") && l.contains("3.000 mm")), "{lines:?}");
    let red =
        meshes::scene(&model, &frame, &meshes::Layers::default()).vertices.iter().filter(|v| v.color == [0.9, 0.05, 0.05, 1.0]).count();
    assert!(red > 0, "the marker is drawn");
}

#[test]
fn a_cylinder_colour_follows_its_extension() {
    assert_eq!(style::diverging(0.0), [1.0, 1.0, 1.0, 1.0]);
    let (red, blue) = (style::diverging(1.0), style::diverging(-1.0));
    assert!(red[0] > 0.9 && red[2] < 0.2, "stretched is red: {red:?}");
    assert!(blue[2] > 0.9 && blue[0] < 0.2, "compressed is blue: {blue:?}");
    assert_eq!(style::diverging(5.0), red, "saturates");
    // More stretch, redder: the green and blue channels fall monotonically.
    let mut last = 1.0;
    for k in 1..=10 {
        let c = style::diverging(k as f64 / 10.0);
        assert!(c[1] < last);
        last = c[1];
    }
}

#[test]
fn pictures_of_any_size_come_back_whole_with_the_contact_drawn() {
    let (model, frame) = impact_frame();
    let mut renderer = Renderer::new().expect("a graphics adapter (CI installs Mesa's software driver)");
    for (w, h) in [(333, 187), (1, 1), (257, 64), (640, 360)] {
        let img = renderer.picture(&model, &frame, koparka_model::View::Side, None, w, h).unwrap();
        assert_eq!((img.width(), img.height()), (w, h));
        if w < 300 {
            // Whole and the right size is all a thumbnail is held to: the arrow is thinner than a pixel.
            continue;
        }
        // A corner is background; the contact point's pixel is the contact's green.
        let corner = img.get_pixel(0, h - 1).0;
        assert!(corner[0] > 200 && corner[1] > 200 && corner[2] > 200, "corner {corner:?}");
        let cam = Camera::new(koparka_model::View::Side, &frame, w, h);
        let c = frame.contact.unwrap();
        let p = cam.project(Vec3::new(c.point_m[0] as f32, c.point_m[1] as f32, 0.0), w, h);
        // A little way along the arrow from the point: the arrow's shaft.
        let along =
            cam.project(Vec3::new((c.point_m[0] + 0.15 * c.normal[0]) as f32, (c.point_m[1] + 0.15 * c.normal[1]) as f32, 0.0), w, h);
        // The greenest pixel round there (a thin shaft is blended into its neighbours by MSAA).
        let mut green = i32::MIN;
        for dx in -1i32..=1 {
            for dy in -1i32..=1 {
                let (x, y) = ((along[0] as i32 + dx).clamp(0, w as i32 - 1), (along[1] as i32 + dy).clamp(0, h as i32 - 1));
                let q = img.get_pixel(x as u32, y as u32).0;
                green = green.max(q[1] as i32 - q[0].max(q[2]) as i32);
            }
        }
        assert!(green > 30, "{w}×{h}: no green arrow near {p:?} (greenness {green})");
    }
    let too_big = renderer.picture(&model, &frame, koparka_model::View::Side, None, 0, 10).unwrap_err().to_string();
    assert!(too_big.contains("pixels a side"), "{too_big}");
}

#[test]
fn the_obstacles_kept_on_the_device_draw_what_one_mesh_drew_and_follow_a_moved_obstacle() {
    let (mut model, state, event) = impact_state();
    let frame = Frame::from_state(&model, &state, Some(&event)).unwrap();
    let (w, h) = (640, 360);
    let mut renderer = Renderer::new().expect("a graphics adapter (CI installs Mesa's software driver)");
    let camera = Camera::new(koparka_model::View::Side, &frame, w, h);
    let split = render::frame_mesh(&model, &frame, &camera, &meshes::Layers::default());
    // The picture as one mesh drew it, the obstacles appended last.
    let mut whole = split.moving.clone();
    whole.append(&meshes::obstacles(&model.obstacles));
    let one = renderer.draw(&render::FrameMesh::of(whole), &camera, w, h).unwrap();
    let kept = renderer.draw(&split, &camera, w, h).unwrap();
    assert!(one == kept, "kept obstacles draw another picture than one mesh");
    let triangles = renderer.obstacle_triangles();
    assert!(triangles > 0);

    // Moved 0.3 m back along its normal, the face is built again, and drawn where it now is.
    model.obstacles[0].pose.translation -= parry3d_f64::glamx::DVec3::from_array(event.normal) * 0.3;
    let moved = renderer.draw(&render::frame_mesh(&model, &frame, &camera, &meshes::Layers::default()), &camera, w, h).unwrap();
    let fresh = Renderer::new().unwrap().draw(&render::frame_mesh(&model, &frame, &camera, &meshes::Layers::default()), &camera, w, h);
    assert!(moved == fresh.unwrap(), "a moved obstacle is drawn as a fresh renderer draws it");
    assert!(moved != kept, "the moved face shows");
    // Without the obstacles' layer none are drawn, and those kept stay for when it comes back.
    let off = meshes::Layers { obstacles: false, ..Default::default() };
    let bare = renderer.draw(&render::frame_mesh(&model, &frame, &camera, &off), &camera, w, h).unwrap();
    assert!(bare != moved);
    assert_eq!(renderer.obstacle_triangles(), triangles);
}

#[test]
fn the_gap_before_contact_is_the_distance_to_each_obstacle_within_a_metre() {
    let model = load("krajewski2012_case_a.toml", &[]);
    let (_, samples) = run_samples(&model);
    let dt = model.sim.dt_s;
    let frame_at = |t: f64| {
        let s = samples.iter().find(|s| s.t_s >= t - 0.5 * dt).unwrap();
        Frame::from_state(&model, &StateRecord::from_sample(s, koparka_sim::PHASE_STEP, dt, 0.0), None).unwrap()
    };
    // 2.7 ms before the impact at 3.7 m/s: about 10 mm.
    let before = frame_at(0.006);
    let [g] = &before.gaps[..] else { panic!("one obstacle, one gap: {:?}", before.gaps) };
    assert_eq!(g.obstacle, "face");
    assert!((0.005..0.015).contains(&g.gap_m), "{}", g.gap_m);
    let length = (0..3).map(|k| (g.from_m[k] - g.to_m[k]).powi(2)).sum::<f64>().sqrt();
    assert!((length - g.gap_m).abs() < 1e-12, "the line is the gap");
    let cap = render::caption(&model, &before, None).join("\n");
    assert!(cap.contains("gap to `face` 10."), "{cap}");
    // At the start, 8.7 ms before the impact at 3.7 m/s, the face is some 32 mm away: within the metre, drawn too.
    assert_eq!(frame_at(0.0).gaps.len(), 1);
    // Just after the impact it touches: no gap to draw, the caption names what it touches.
    let (model, frame) = impact_frame();
    assert!(frame.gaps.is_empty(), "{:?}", frame.gaps);
    assert!(render::caption(&model, &frame, None).join("\n").contains("contact on `face` (gap 0)"));
}

#[test]
fn a_drawn_body_inside_an_obstacle_is_marked_and_named() {
    // rock_push_all holding at 0.08 s: the edge holds against the rock's corner while the drawn
    // bucket passes into the rock, which the model does not see.
    let model = load("rock_push_all.toml", &[]);
    let (_, samples) = run_samples(&model);
    let s = samples.iter().find(|s| s.t_s >= 0.08 - 5e-6).unwrap();
    let frame = Frame::from_state(&model, &StateRecord::from_sample(s, koparka_sim::PHASE_STEP, model.sim.dt_s, 0.0), None).unwrap();
    let [o] = &frame.overlaps[..] else { panic!("{:?}", frame.overlaps) };
    assert_eq!((o.link.as_str(), o.obstacle.as_str()), ("bucket", "rock"));
    assert!(o.depth_m > 0.01 && o.depth_m < 0.5, "{}", o.depth_m);
    let cap = render::caption(&model, &frame, None).join("\n");
    assert!(cap.contains("UNMODELLED OVERLAP (red): the bucket drawn") && cap.contains("inside `rock`"), "{cap}");
    // Its outline is drawn in red.
    let camera = Camera::new(koparka_model::View::Side, &frame, 640, 360);
    let mesh = render::frame_mesh(&model, &frame, &camera, &meshes::Layers::default()).moving;
    assert!(mesh.vertices.iter().any(|v| v.color == style::OVERLAP), "the overlap's outline");
    // Case a's face is the paper's endless half-space: only the bucket, which carries the edge, is tested against it.
    let (_, frame) = impact_frame();
    assert!(frame.overlaps.iter().all(|o| o.link == "bucket"), "{:?}", frame.overlaps);
}

#[test]
fn the_wireframe_shows_each_face_normal_and_flags_a_face_turned_over() {
    let model = load("trench_wall_mesh.toml", &[]);
    let clean = meshes::wireframe(&model.obstacles);
    assert!(clean.triangles() > 100, "edges and normals drawn");
    assert!(!clean.vertices.iter().any(|v| v.color == style::MISORIENTED), "the trench is wound consistently");
    // The same trench with one of its near wall's triangles turned over (the scene itself would be
    // refused: the edge starts inside such a mesh). Only that face is flagged.
    let mut model = model;
    let (vertices, mut triangles) = koparka_sim::geometry::triangles(model.obstacles[0].shape.as_ref()).unwrap();
    triangles[2] = [triangles[2][0], triangles[2][2], triangles[2][1]];
    let v: Vec<parry3d_f64::glamx::DVec3> = vertices.iter().map(|p| parry3d_f64::glamx::DVec3::from_array(*p)).collect();
    model.obstacles[0].shape = parry3d_f64::shape::SharedShape::trimesh(v, triangles).unwrap();
    let m = meshes::wireframe(&model.obstacles);
    let red = m.vertices.iter().filter(|v| v.color == style::MISORIENTED).count();
    assert_eq!(red, 3, "one face filled red");
    let tris = [[0, 1, 3], [0, 3, 2], [3, 5, 2], [2, 5, 4], [4, 5, 7], [4, 7, 6]];
    let mut turned = tris;
    turned[2] = [3, 2, 5];
    assert_eq!(koparka_sim::geometry::misoriented(&turned).iter().filter(|b| **b).count(), 1);
}

#[test]
fn a_mesh_contact_outlines_the_face_touched() {
    // The trench's first strike is on its near wall: the face outlined is a triangle of it.
    let model = load("trench_wall_mesh.toml", &[]);
    let mut shots = koparka_record::frame::Snapshots::new(
        &model,
        vec![koparka_model::Picture {
            name: "x".into(),
            at: koparka_model::PictureTime::Impact,
            camera: koparka_model::View::Contact,
            width: 64,
            height: 36,
            wireframe: false,
        }],
    );
    koparka_sim::run(&model, &mut shots).unwrap();
    let frame = shots.into_moments().pop().unwrap().frame(&model).unwrap();
    let face = frame.contact.and_then(|c| c.face).expect("a mesh contact has its face");
    assert!(face.iter().all(|v| (2.89..3.06).contains(&v[0]) && (-4.61..-1.99).contains(&v[1])), "the near wall: {face:?}");
}

#[test]
fn a_bucket_mesh_is_drawn_in_place_of_the_shell_and_carried_with_the_recording() {
    let dir = koparka_testkit::tempdir("bucket-mesh");
    // A wedge from the pin to the edge, in the bucket's frame (x to K at 1.6 m, z along the pin).
    std::fs::write(
        dir.join("bucket.obj"),
        "v 0 0 -0.5\nv 0 0 0.5\nv 1.6 0 -0.5\nv 1.6 0 0.5\nv 0.8 0.6 -0.5\nv 0.8 0.6 0.5\nf 1 3 5\nf 2 6 4\nf 1 2 4 3\nf 3 4 6 5\nf 5 6 2 1\n",
    )
    .unwrap();
    let scene = std::fs::read_to_string(scenes_dir().join("krajewski2012_case_a.toml"))
        .unwrap()
        .replace("[[machine.links]]\nname = \"boom\"", "[machine.bucket]\nmesh = \"bucket.obj\"\n\n[[machine.links]]\nname = \"boom\"");
    std::fs::write(dir.join("a.toml"), &scene).unwrap();
    let model = koparka_scene::load(&dir.join("a.toml"), &[]).unwrap();
    let (v, t) = model.machine.bucket_mesh.as_ref().expect("the mesh read");
    assert_eq!((v.len(), t.len()), (6, 8));
    assert!(model.scene_files.iter().any(|f| f.name == "bucket.obj"), "attached to the recording");
    let (_, frame) = impact_frame();
    let camera = Camera::new(koparka_model::View::Side, &frame, 640, 360);
    let shell = render::frame_mesh(&load("krajewski2012_case_a.toml", &[]), &frame, &camera, &meshes::Layers::default()).moving;
    let meshed = render::frame_mesh(&model, &frame, &camera, &meshes::Layers::default()).moving;
    let bucket = |m: &Mesh| m.vertices.iter().filter(|v| v.color == style::BUCKET).count();
    assert_eq!(bucket(&meshed), 8 * 3, "the mesh's triangles, not the shell's");
    assert!(bucket(&shell) > bucket(&meshed));
    // A mesh file that is not there is named at its key.
    std::fs::write(dir.join("b.toml"), scene.replace("bucket.obj", "nope.obj")).unwrap();
    let e = koparka_scene::load(&dir.join("b.toml"), &[]).unwrap_err().to_string();
    assert!(e.contains("machine.bucket.mesh") && e.contains("nope.obj"), "{e}");
}

#[test]
fn caption_numbers_that_round_to_zero_carry_no_sign() {
    use koparka_model::units::{fixed, signed};
    assert_eq!(fixed(-1e-17, 3), "0.000");
    assert_eq!(fixed(-0.0004, 3), "0.000");
    assert_eq!(fixed(-0.0006, 3), "-0.001");
    assert_eq!(fixed(1.2044, 3), "1.204");
    assert_eq!(signed(0.0, 2), "+0.00");
    assert_eq!(signed(-1e-9, 2), "+0.00");
    assert_eq!(signed(-0.5, 1), "-0.5");
    assert_eq!(signed(745.83, 1), "+745.8");
}

#[test]
fn text_drawn_from_the_glyph_cache_is_the_text_drawn_first() {
    use koparka_render::text;
    let blank = || image::RgbaImage::from_pixel(120, 40, image::Rgba([255, 255, 255, 255]));
    let (mut first, mut again) = (blank(), blank());
    // A size and pen positions no other test uses, so that the first draw rasterises.
    text::draw(&mut first, 3.3, 2.6, 19.7, "Ag 0.5", [20, 20, 24]);
    text::draw(&mut again, 3.3, 2.6, 19.7, "Ag 0.5", [20, 20, 24]);
    let inked = first.pixels().filter(|p| p.0[0] < 128).count();
    assert!(inked > 40, "only {inked} dark pixels");
    assert_eq!(first, again);
    // A quarter pixel further along draws the same glyphs a quarter pixel on: other pixels.
    let mut moved = blank();
    text::draw(&mut moved, 3.55, 2.6, 19.7, "Ag 0.5", [20, 20, 24]);
    assert_ne!(first, moved);
    // Sizes past the limit, or not numbers, draw nothing.
    for size in [1e6, f32::NAN, 0.0, -3.0] {
        let mut img = blank();
        text::draw(&mut img, 3.0, 3.0, size, "Ag", [0, 0, 0]);
        assert_eq!(img, blank(), "size {size}");
    }
}
