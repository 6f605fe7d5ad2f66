//! Rendering one simulated 640x480 view of the default rig (target: <= 2 ms), in YUYV and
//! GREY, with noise, drift and shadows on, for the mesh subject (skinning its 13 380 vertices
//! and rasterising its 26 756 triangles included) and the primitives: the per-frame cost the
//! simulated backend adds.

use criterion::{criterion_group, criterion_main, Criterion};
use rigtrack::capture::sim::SimWorld;
use rigtrack::motion::select::{rig_motion, MotionChoice};
use std::hint::black_box;
use std::path::Path;

fn world(pixel_format: &str, model: &str) -> SimWorld {
    let text = rig_config::DEFAULT_RIG_TOML
        .replace(
            "pixel_format = \"YUYV\"",
            &format!("pixel_format = \"{pixel_format}\""),
        )
        .replace("model = \"mesh\"", &format!("model = \"{model}\""));
    let rig =
        rig_config::parse_rig(&text, "bench.toml", Path::new(".")).expect("valid default rig");
    let (motion, _) = rig_motion(
        &rig,
        &MotionChoice {
            duration: 5.0,
            ..MotionChoice::default()
        },
    )
    .expect("gait");
    SimWorld::new(&rig, &motion).expect("sim world")
}

fn render_one_view(c: &mut Criterion) {
    for (format, model) in [
        ("YUYV", "mesh"),
        ("GREY", "mesh"),
        ("YUYV", "primitives"),
        ("GREY", "primitives"),
    ] {
        let w = world(format, model);
        let f = w.format(0);
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut mask = vec![0u8; f.pixel_count()];
        let mut shapes = w.scratch(0);
        // Frames with the subject in view (after the empty room).
        let (first, mut k) = (w.empty_frames(), 0u64);
        c.bench_function(&format!("render 640x480 {format} view, {model}"), |b| {
            b.iter(|| {
                k = (k + 1) % 300;
                w.render_frame(0, first + k, &mut shapes, &mut buf, &mut mask);
                black_box(&buf);
            })
        });
    }
}

/// The mesh subject's two stages alone: skinning (once per frame for all cameras could share
/// it; today each camera skins) and rasterising into one view.
fn mesh_stages(c: &mut Criterion) {
    let w = world("YUYV", "mesh");
    let mesh = w.mesh.as_ref().expect("the default rig renders the mesh");
    let mut scratch = w.scratch(0);
    let camera = rigtrack::geometry::PinholeCamera::from_rig(
        &rig_config::default_rig().expect("default rig").cameras[0],
    );
    let poses: Vec<_> = (0..300)
        .filter_map(|k| w.ground_truth_pose(0, w.empty_frames() + k))
        .collect();
    let mut k = 0;
    c.bench_function("skin the mesh (13380 vertices)", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            mesh.skin(&poses[k], &mut scratch.posed);
            black_box(&scratch.posed);
        })
    });
    let light = glam::Vec3::new(0.3, 1.0, 0.2).normalize();
    let frame = scratch.frame.as_mut().expect("a mesh frame");
    c.bench_function("rasterise the mesh in one 640x480 view", |b| {
        b.iter(|| {
            frame.draw(&camera, &scratch.posed, mesh.triangles(), light);
            black_box(frame.bbox());
        })
    });
}

criterion_group!(benches, render_one_view, mesh_stages);
criterion_main!(benches);
