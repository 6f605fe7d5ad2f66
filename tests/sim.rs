//! The simulated camera rig: masks agree with the images and with an independent geometric
//! check, the same seed gives the same bytes, drop schedules and corruptions are honoured,
//! timestamps stay within the configured jitter, the rig file chooses the clothing, the
//! rendered body differs from the tracker's, and `record` writes a recording that replays
//! byte for byte.

use glam::DVec2;
use rig_config::Rig;
use rigtrack::body::{humanoid, BodyPart, PlacedShape};
use rigtrack::capture::replay::ReplaySource;
use rigtrack::capture::sim::SimWorld;
use rigtrack::capture::{CaptureError, FrameSource};
use rigtrack::geometry::PinholeCamera;
use rigtrack::motion::select::{rig_motion, MotionChoice};
mod common;

use common::small_rig_text;
use std::path::Path;
use std::sync::Arc;

/// Most tests want the subject from frame 0.
fn rig(sim: &str) -> Rig {
    let sim = format!("empty_frames = 0\n{sim}");
    rig_config::parse_rig(&small_rig_text(&sim, "YUYV"), "test.toml", Path::new(".")).unwrap()
}

fn world(rig: &Rig, seconds: f64) -> Arc<SimWorld> {
    let (motion, _) = rig_motion(
        rig,
        &MotionChoice {
            duration: seconds,
            ..MotionChoice::default()
        },
    )
    .unwrap();
    Arc::new(SimWorld::new(rig, &motion).unwrap())
}

const CLEAN: &str = "noise_sigma = 0.0\nillumination_drift = 0.0\nshadows = false\n";

#[test]
fn masks_agree_with_the_rendered_images() {
    let rig = rig(CLEAN);
    let w = world(&rig, 1.0);
    let mut shapes = rigtrack::capture::sim::RenderScratch::default();
    for cam in 0..2 {
        let f = w.format(cam);
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut mask = vec![0u8; f.pixel_count()];
        w.render_frame(cam, 30, &mut shapes, &mut buf, &mut mask);
        let bg = w.background(cam);
        let fg = mask.iter().filter(|&&m| m == 255).count();
        assert!(fg > 500, "camera {cam}: only {fg} foreground pixels");
        let mut differ = 0;
        for i in 0..f.pixel_count() {
            let (y, y_bg) = (buf[2 * i], bg[2 * i]);
            match mask[i] {
                0 => assert_eq!(
                    y, y_bg,
                    "camera {cam} pixel {i}: background changed outside the mask"
                ),
                255 => differ += usize::from(y != y_bg),
                m => panic!("mask value {m}"),
            }
        }
        assert!(
            differ as f64 > 0.9 * fg as f64,
            "camera {cam}: {differ} of {fg} subject pixels differ from the background"
        );
    }
}

/// Is the pixel's ray inside any shape somewhere along its way? Marches in 5 mm steps near
/// the subject using `PlacedShape::contains` (independent of the renderer's intersections).
fn ray_hits(
    camera: &PinholeCamera,
    shapes: &[PlacedShape],
    px: DVec2,
    near: f64,
    far: f64,
) -> bool {
    let ray = camera.unproject(px);
    let mut t = near;
    while t < far {
        let p = ray.origin + ray.direction * t;
        if shapes.iter().any(|s| s.contains(p)) {
            return true;
        }
        t += 0.005;
    }
    false
}

#[test]
fn masks_agree_with_an_independent_geometric_check() {
    let rig = rig(CLEAN);
    let w = world(&rig, 1.0);
    let mut shapes = rigtrack::capture::sim::RenderScratch::default();
    let cam = 0;
    let f = w.format(cam);
    let mut buf = vec![0u8; f.frame_bytes()];
    let mut mask = vec![0u8; f.pixel_count()];
    w.render_frame(cam, 12, &mut shapes, &mut buf, &mut mask);
    let camera = PinholeCamera::from_rig(&rig.cameras[cam]);
    let root = w.ground_truth_pose(cam, 12).unwrap().root_translation();
    let dist = (root - camera.centre()).length();
    let (wid, hei) = (f.width as usize, f.height as usize);
    let (mut tested, mut wrong) = (0, 0);
    let (mut x0, mut y0, mut x1, mut y1) = (wid, hei, 0, 0);
    for (i, &m) in mask.iter().enumerate() {
        if m == 255 {
            x0 = x0.min(i % wid);
            x1 = x1.max(i % wid);
            y0 = y0.min(i / wid);
            y1 = y1.max(i / wid);
        }
    }
    for y in (y0.saturating_sub(4)..(y1 + 5).min(hei)).step_by(2) {
        for x in (x0.saturating_sub(4)..(x1 + 5).min(wid)).step_by(2) {
            let hit = ray_hits(
                &camera,
                &shapes.shapes,
                DVec2::new(x as f64 + 0.5, y as f64 + 0.5),
                dist - 1.2,
                dist + 1.2,
            );
            tested += 1;
            wrong += usize::from(hit != (mask[y * wid + x] == 255));
        }
    }
    // Only rays grazing a surface within the 5 mm step may disagree.
    assert!(
        (wrong as f64) < 0.01 * tested as f64,
        "{wrong} of {tested} pixels disagree"
    );
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let a = world(&rig("seed = 42\n"), 0.5);
    let b = world(&rig("seed = 42\n"), 0.5);
    let c = world(&rig("seed = 43\n"), 0.5);
    let frame = |w: &Arc<SimWorld>| {
        let mut s = w.sources();
        let mut buf = vec![0u8; w.format(1).frame_bytes()];
        s[1].next_frame(&mut buf).unwrap();
        s[1].next_frame(&mut buf).unwrap();
        buf
    };
    assert_eq!(frame(&a), frame(&b));
    assert_ne!(frame(&a), frame(&c));
}

#[test]
fn drop_schedules_are_honoured() {
    let w = world(
        &rig("drop = [\"cam1:5-9\", \"all:20-21\", \"random:0.1\"]\n"),
        5.0,
    );
    let mut sources = w.sources();
    let total = w.frame_count(0);
    for (c, source) in sources.iter_mut().enumerate() {
        let mut buf = vec![0u8; source.format().frame_bytes()];
        let mut seen = Vec::new();
        while let Ok(meta) = source.next_frame(&mut buf) {
            seen.push(meta.sequence);
        }
        assert!(
            seen.windows(2).all(|p| p[0] < p[1]),
            "sequence numbers rise"
        );
        for s in 20..=21 {
            assert!(!seen.contains(&s), "camera {c} delivered frame {s}");
        }
        if c == 1 {
            assert!(
                (5..=9).all(|s| !seen.contains(&s)),
                "cam1 delivered a frame in 5-9"
            );
        }
        // The random rate: the window drops are excluded from the count.
        let window = if c == 1 { 7 } else { 2 };
        let random_drops = total as usize - seen.len() - window;
        let rate = random_drops as f64 / total as f64;
        assert!(
            (0.06..0.14).contains(&rate),
            "camera {c}: random drop rate {rate:.3}"
        );
    }
}

#[test]
fn timestamps_stay_within_the_configured_jitter_and_skew() {
    let w = world(&rig("jitter_us = 300\nskew_us = { cam1 = 1500 }\n"), 2.0);
    let mut sources = w.sources();
    for (c, source) in sources.iter_mut().enumerate() {
        let mut buf = vec![0u8; source.format().frame_bytes()];
        let skew = if c == 1 { 1500.0 } else { 0.0 };
        let mut max_dev = 0.0f64;
        let mut first = None;
        while let Ok(meta) = source.next_frame(&mut buf) {
            let t0 = *first
                .get_or_insert(meta.timestamp_us as f64 - meta.sequence as f64 * 1e6 / 60.0 - skew);
            let nominal = t0 + meta.sequence as f64 * 1e6 / 60.0 + skew;
            max_dev = max_dev.max((meta.timestamp_us as f64 - nominal).abs());
        }
        assert!(
            max_dev <= 600.5,
            "camera {c}: timestamps deviate by {max_dev} us"
        );
        assert!(
            max_dev > 100.0,
            "camera {c}: no jitter at all ({max_dev} us)"
        );
    }
    assert!(w.timestamp_us(1, 10) as i64 - w.timestamp_us(0, 10) as i64 > 800);
}

#[test]
fn corruptions_and_stops_are_delivered_as_configured() {
    let w = world(&rig("corrupt = [\"cam0:2-2:garbage\", \"cam0:3-3:truncate\", \"cam0:4-4:error\"]\nstop = [\"cam1:6\"]\n"), 1.0);
    let mut s = w.sources();
    let n = w.format(0).frame_bytes();
    let mut buf = vec![0u8; n];
    let mut clean = vec![0u8; n];
    let mut mask = vec![0u8; w.format(0).pixel_count()];
    let mut shapes = rigtrack::capture::sim::RenderScratch::default();
    for frame in 0..5u64 {
        let meta = s[0].next_frame(&mut buf).unwrap();
        assert_eq!(meta.sequence, frame);
        w.render_frame(0, frame, &mut shapes, &mut clean, &mut mask);
        match frame {
            2 => assert!(buf != clean && meta.bytes_used == n && !meta.error_flag),
            3 => assert_eq!(meta.bytes_used, n / 2),
            4 => assert!(meta.error_flag && buf == clean),
            _ => assert!(buf == clean && meta.bytes_used == n && !meta.error_flag),
        }
    }
    for _ in 0..6 {
        s[1].next_frame(&mut buf).unwrap();
    }
    assert!(matches!(
        s[1].next_frame(&mut buf),
        Err(CaptureError::Timeout { .. })
    ));
}

#[test]
fn the_rendered_body_is_not_the_trackers_model() {
    let rig = rig("length_perturbation = 0.05\nradius_perturbation = 0.15\n");
    let w = world(&rig, 0.2);
    let tracker = humanoid(&rig.subject).unwrap();
    for part in [
        BodyPart::Thigh,
        BodyPart::Shank,
        BodyPart::UpperArm,
        BodyPart::Forearm,
    ] {
        let ratio = w.rendered_body.segment_length(part) / tracker.segment_length(part);
        assert!(
            (ratio - 1.05).abs() < 1e-9 || (ratio - 0.95).abs() < 1e-9,
            "{part:?}: {ratio}"
        );
    }
    let radius = |m: &rigtrack::body::BodyModel| match m
        .shapes
        .iter()
        .find(|s| s.part == BodyPart::Thigh)
        .unwrap()
        .kind
    {
        rigtrack::body::ShapeKind::Capsule { radius, .. } => radius,
        _ => unreachable!(),
    };
    let r = radius(&w.rendered_body) / radius(&tracker);
    assert!((r - 1.15).abs() < 1e-9 || (r - 0.85).abs() < 1e-9, "{r}");
    // The feet stay on the floor.
    let mut placed = Vec::new();
    w.rendered_body
        .place_shapes(&w.ground_truth_pose(0, 0).unwrap(), &mut placed);
    let low = placed
        .iter()
        .map(PlacedShape::lowest_y)
        .fold(f64::MAX, f64::min);
    assert!(low.abs() < 0.03, "lowest point {low}");
}

#[test]
fn grey_frames_carry_the_yuyv_luma() {
    let yuyv = rig(CLEAN);
    let grey = rig_config::parse_rig(
        &small_rig_text(&format!("empty_frames = 0\n{CLEAN}"), "GREY"),
        "grey.toml",
        Path::new("."),
    )
    .unwrap();
    let (wy, wg) = (world(&yuyv, 0.5), world(&grey, 0.5));
    let mut shapes = rigtrack::capture::sim::RenderScratch::default();
    let mut by = vec![0u8; wy.format(0).frame_bytes()];
    let mut bg = vec![0u8; wg.format(0).frame_bytes()];
    let mut mask = vec![0u8; wy.format(0).pixel_count()];
    wy.render_frame(0, 10, &mut shapes, &mut by, &mut mask);
    wg.render_frame(0, 10, &mut shapes, &mut bg, &mut mask);
    assert_eq!(bg.len() * 2, by.len());
    let same = bg
        .iter()
        .enumerate()
        .filter(|(i, &g)| by[2 * i] == g)
        .count();
    assert_eq!(same, bg.len());
}

#[test]
fn record_writes_a_recording_that_replays_byte_for_byte() {
    let text = small_rig_text("drop = [\"cam1:2-2\"]\nempty_frames = 0\n", "YUYV");
    let rig = rig_config::parse_rig(&text, "small.toml", Path::new(".")).unwrap();
    let (motion, _) = rig_motion(
        &rig,
        &MotionChoice {
            duration: 1.0,
            ..MotionChoice::default()
        },
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let summary = rigtrack::record::record(
        &rig,
        &text,
        "small.toml",
        &motion,
        dir.path(),
        rigtrack::record::RecordOptions {
            frames: Some(5),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(summary.frames_written, vec![5, 4]);
    assert_eq!(summary.frames_missing, vec![0, 1]);
    let replay_rig = rig_config::load_rig(&summary.rig_file).unwrap();
    let world = Arc::new(SimWorld::new(&rig, &motion).unwrap());
    for (c, cam) in replay_rig.cameras.iter().enumerate() {
        let rig_config::CameraSource::Replay(dir) = &cam.source else {
            panic!("{:?}", cam.source)
        };
        let mut replay = ReplaySource::open(&cam.id, dir, world.format(c)).unwrap();
        let mut live = world.sources().remove(c);
        let mut a = vec![0u8; world.format(c).frame_bytes()];
        let mut b = a.clone();
        let mut count = 0;
        while let Ok(ma) = replay.next_frame(&mut a) {
            let mb = live.next_frame(&mut b).unwrap();
            assert_eq!(ma, mb);
            assert_eq!(a, b, "camera {c} frame {}", ma.sequence);
            let mask = image::open(
                dir.parent()
                    .unwrap()
                    .join("ground_truth")
                    .join(&cam.id)
                    .join(format!("{:06}.png", ma.sequence)),
            )
            .unwrap()
            .into_luma8();
            assert_eq!(mask.as_raw().as_slice(), live.last_mask());
            count += 1;
        }
        assert_eq!(count, summary.frames_written[c]);
    }
    // The written rig opens as replay sources with the recorded frames.
    let mut sources = rigtrack::capture::open_rig_sources(&replay_rig, None).unwrap();
    let mut buf = vec![0u8; world.format(1).frame_bytes()];
    let seqs: Vec<u64> =
        std::iter::from_fn(|| sources[1].next_frame(&mut buf).ok().map(|m| m.sequence)).collect();
    assert_eq!(seqs, vec![0, 1, 3, 4]);
    // Replayed frames carry the recorded ground-truth pose.
    let mut replay0 = rigtrack::capture::open_rig_sources(&replay_rig, None)
        .unwrap()
        .remove(0);
    let mut buf0 = vec![0u8; world.format(0).frame_bytes()];
    let meta = replay0.next_frame(&mut buf0).unwrap();
    let recorded = replay0.ground_truth_pose().expect("poses.csv read back");
    let truth = world.ground_truth_pose(0, meta.sequence).unwrap();
    assert!(recorded
        .values()
        .iter()
        .zip(truth.values())
        .all(|(a, b)| (a - b).abs() < 1e-8));
    let poses = std::fs::read_to_string(dir.path().join("ground_truth/poses.csv")).unwrap();
    assert_eq!(poses.lines().count(), 6);
    assert!(poses.starts_with("frame,root_tx,root_ty,root_tz"));
}

#[test]
fn the_scene_is_empty_for_the_configured_frames_then_the_subject_walks_in() {
    let w = world(&rig("empty_frames = 5\n"), 0.5);
    let mut shapes = rigtrack::capture::sim::RenderScratch::default();
    let f = w.format(0);
    let mut buf = vec![0u8; f.frame_bytes()];
    let mut mask = vec![0u8; f.pixel_count()];
    for frame in [0u64, 4] {
        w.render_frame(0, frame, &mut shapes, &mut buf, &mut mask);
        assert!(
            mask.iter().all(|&m| m == 0),
            "frame {frame} shows the subject"
        );
        assert!(w.ground_truth_pose(0, frame).is_none());
    }
    w.render_frame(0, 5, &mut shapes, &mut buf, &mut mask);
    assert!(mask.contains(&255));
    assert_eq!(
        w.ground_truth_pose(0, 5),
        Some(w.ground_truth_motion().frames()[0])
    );
    assert_eq!(
        w.frame_count(0),
        5 + w.ground_truth_motion().frames().len() as u64
    );
}

#[test]
fn the_rig_file_chooses_the_clothing_and_only_the_clothing() {
    let plain = rig(CLEAN);
    let green = rig(&format!("{CLEAN}[sim.clothing]\nshirt = [20, 200, 20]\n"));
    assert_eq!(green.sim.clothing.shirt, [20.0, 200.0, 20.0]);
    assert_eq!(green.sim.clothing.trousers, plain.sim.clothing.trousers);
    let (a, b) = (world(&plain, 1.0), world(&green, 1.0));
    let mut shapes = rigtrack::capture::sim::RenderScratch::default();
    let f = a.format(0);
    let (mut buf_a, mut buf_b) = (vec![0u8; f.frame_bytes()], vec![0u8; f.frame_bytes()]);
    let (mut mask_a, mut mask_b) = (vec![0u8; f.pixel_count()], vec![0u8; f.pixel_count()]);
    a.render_frame(0, 30, &mut shapes, &mut buf_a, &mut mask_a);
    b.render_frame(0, 30, &mut shapes, &mut buf_b, &mut mask_b);
    assert_eq!(mask_a, mask_b, "the clothing moved the silhouette");
    let (mut inside, mut changed) = (0, 0);
    for i in 0..f.pixel_count() {
        let (ya, yb) = (buf_a[2 * i], buf_b[2 * i]);
        if mask_a[i] == 0 {
            assert_eq!(ya, yb, "pixel {i}: the room changed");
        } else {
            inside += 1;
            changed += usize::from(ya != yb || buf_a[2 * i + 1] != buf_b[2 * i + 1]);
        }
    }
    // No noise: a changed byte is a changed colour. The shirt (torso, upper arms) is a good
    // part of the silhouette; trousers, skin and shoes are not changed.
    assert!(
        changed * 10 > inside && changed * 10 < inside * 9,
        "{changed} of {inside} subject pixels changed"
    );
}
