//! Rendering one simulated 640x480 view of the default rig (target: <= 2 ms), in YUYV and
//! GREY, with noise, drift and shadows on: the per-frame cost the simulated backend adds.

use criterion::{criterion_group, criterion_main, Criterion};
use rigtrack::capture::sim::SimWorld;
use rigtrack::motion::select::{rig_motion, MotionChoice};
use std::hint::black_box;
use std::path::Path;

fn world(pixel_format: &str) -> SimWorld {
    let text = rig_config::DEFAULT_RIG_TOML.replace(
        "pixel_format = \"YUYV\"",
        &format!("pixel_format = \"{pixel_format}\""),
    );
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
    for format in ["YUYV", "GREY"] {
        let w = world(format);
        let f = w.format(0);
        let mut buf = vec![0u8; f.frame_bytes()];
        let mut mask = vec![0u8; f.pixel_count()];
        let mut shapes = Vec::with_capacity(32);
        let mut frame = 0u64;
        c.bench_function(&format!("render 640x480 {format} view"), |b| {
            b.iter(|| {
                frame = (frame + 1) % 300;
                w.render_frame(0, frame, &mut shapes, &mut buf, &mut mask);
                black_box(&buf);
            })
        });
    }
}

criterion_group!(benches, render_one_view);
criterion_main!(benches);
