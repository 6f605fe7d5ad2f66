//! Segmentation cost per 640x480 YUYV view of the default rig (one core): background model
//! (gain estimate + per-pixel log-likelihood ratio) with the fast mask, and the exact distance
//! transform of the silhouette boundary, and the level-set refinement with its local
//! foreground colour model.

use criterion::{criterion_group, criterion_main, Criterion};
use rigtrack::capture::sim::SimWorld;
use rigtrack::capture::FrameSource;
use rigtrack::geometry::PinholeCamera;
use rigtrack::motion::select::{rig_motion, MotionChoice};
use rigtrack::segment::background::floor_shadow_region;
use rigtrack::segment::{BackgroundModel, DistanceTransform, MaskCleaner};
use std::hint::black_box;
use std::sync::Arc;

fn segment(c: &mut Criterion) {
    let rig = rig_config::default_rig().expect("default rig");
    let (motion, _) = rig_motion(
        &rig,
        &MotionChoice {
            duration: 2.0,
            ..MotionChoice::default()
        },
    )
    .expect("gait");
    let world = Arc::new(SimWorld::new(&rig, &motion).expect("sim"));
    let mut source = world.sources().remove(0);
    let f = source.format();
    let mut buf = vec![0u8; f.frame_bytes()];
    let region = floor_shadow_region(&PinholeCamera::from_rig(&rig.cameras[0]), &rig.volume, 1.0);
    let mut model = BackgroundModel::new(f, rig.segmentation, region);
    while !model.is_ready() {
        source.next_frame(&mut buf).expect("empty frame");
        model.learn(&buf);
    }
    for _ in 0..20 {
        source.next_frame(&mut buf).expect("frame");
    }
    let (w, h) = (f.width as usize, f.height as usize);
    let mut cleaner = MaskCleaner::new(w, h);
    let mut mask = vec![0u8; w * h];
    c.bench_function("background model + fast mask 640x480 YUYV", |b| {
        b.iter(|| {
            model.classify(&buf);
            cleaner.run(&model.llr, 0.0, 150, &mut mask);
            black_box(&mask);
        })
    });
    // The whole per-frame background work: classify, mask, and the slow background update.
    c.bench_function("background model + fast mask + update 640x480 YUYV", |b| {
        b.iter(|| {
            model.classify(&buf);
            cleaner.run(&model.llr, 0.0, 150, &mut mask);
            model.update(&buf, &mask);
            black_box(&mask);
        })
    });
    // Silhouette boundary: foreground pixels with a background 4-neighbour.
    let mut boundary = vec![0u8; w * h];
    rigtrack::segment::distance::boundary_sites(&mask, w, (0, 0, w, h), &mut boundary);
    // Level-set refinement against the tracker's model silhouette at the true pose.
    let body = rigtrack::body::humanoid(&rig.subject).expect("body");
    let seq = source.last_frame().expect("a frame");
    let pose = world.ground_truth_pose(0, seq).expect("subject present");
    let mut shapes = Vec::new();
    body.place_shapes(&pose, &mut shapes);
    let raster =
        rigtrack::body::raster::ShapeRaster::new(&PinholeCamera::from_rig(&rig.cameras[0]));
    let mut silhouette = vec![0u8; w * h];
    raster.silhouette(&shapes, &mut silhouette);
    model.classify(&buf);
    let mut refined = vec![0u8; w * h];
    let mut foreground = rigtrack::segment::LocalForeground::new(w, h);
    let level_set = rigtrack::segment::LevelSet::new(w, h, false);
    let region = level_set
        .region(&silhouette)
        .expect("the subject is in view");
    c.bench_function("local foreground colour over the level set's region", |b| {
        b.iter(|| {
            foreground.apply(&buf, &model, &silhouette, region);
            black_box(&foreground.llr);
        })
    });
    for half in [false, true] {
        let mut settings = rig.segmentation;
        settings.level_set_half_resolution = half;
        let mut ls = rigtrack::segment::LevelSet::new(w, h, half);
        let name = format!(
            "level set {} steps with the local foreground colour, {} resolution",
            settings.level_set_steps,
            if half { "half" } else { "full" }
        );
        c.bench_function(&name, |b| {
            b.iter(|| {
                ls.refine_with_colour(&buf, &model, &silhouette, &settings, &mut refined);
                black_box(&refined);
            })
        });
    }
    c.bench_function("model silhouette raster 640x480", |b| {
        b.iter(|| {
            raster.silhouette(&shapes, &mut silhouette);
            black_box(&silhouette);
        })
    });
    let mut bd = rigtrack::segment::BoundaryDistance::new(w, h);
    c.bench_function("boundary distance over the silhouette box + 32 px", |b| {
        b.iter(|| {
            bd.compute(&mask, 32);
            black_box(&bd.roi);
        })
    });
    let mut dt = DistanceTransform::new(w, h);
    c.bench_function("distance transform 640x480 with nearest sites", |b| {
        b.iter(|| {
            dt.compute(&boundary);
            black_box(&dt.dist2);
        })
    });
}

criterion_group!(benches, segment);
criterion_main!(benches);
