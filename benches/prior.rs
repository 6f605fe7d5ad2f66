//! Matching the recent track against a motion database of 20 000 frames × 16 speed scales
//! (the [prior] target: ≤ 0.5 ms per frame set), by the pivot-bounded exact search, against the
//! full scan it must agree with.

use criterion::{criterion_group, criterion_main, Criterion};
use rigtrack::body::humanoid;
use rigtrack::motion::{generate_gait, GaitParams};
use rigtrack::prior::database::{pose_features, MATCH_STRIDE};
use rigtrack::prior::{full_scan, Clip, MotionDatabase, Searcher};
use std::hint::black_box;

fn database() -> (MotionDatabase, Vec<Vec<f32>>) {
    let rig = rig_config::default_rig().unwrap();
    let body = humanoid(&rig.subject).unwrap();
    // 20 000 frames at 60 fps: a long turning walk and a jog.
    let walk = generate_gait(
        &body,
        &GaitParams {
            duration: 200.0,
            turn_rate: 0.2,
            fps: 60.0,
            ..GaitParams::walking()
        },
    )
    .unwrap();
    let jog = generate_gait(
        &body,
        &GaitParams {
            duration: 133.3,
            fps: 60.0,
            ..GaitParams::jogging()
        },
    )
    .unwrap();
    let frames = walk.frames().len() + jog.frames().len();
    let clips = vec![
        Clip {
            name: "walk".into(),
            motion: walk,
        },
        Clip {
            name: "jog".into(),
            motion: jog,
        },
    ];
    let db = MotionDatabase::new(&body.skeleton, clips, 60.0, 0.1, 5);
    eprintln!(
        "database: {frames} frames, {} scaled copies, {} frames in all",
        db.copies.len(),
        db.frame_count()
    );
    // Queries from a walk of another speed and cadence.
    let query = generate_gait(
        &body,
        &GaitParams {
            speed: 1.0,
            step_frequency: 1.6,
            duration: 4.0,
            fps: 60.0,
            ..GaitParams::walking()
        },
    )
    .unwrap();
    let (d, m) = (db.dims, db.match_frames);
    let histories = (30..query.frames().len())
        .step_by(11)
        .map(|t| {
            let mut h = vec![0f32; d * m];
            for v in 0..m {
                pose_features(
                    &query.frames()[t - v * MATCH_STRIDE],
                    &db.weights,
                    &mut h[v * d..(v + 1) * d],
                );
            }
            h
        })
        .collect();
    (db, histories)
}

fn bench(c: &mut Criterion) {
    let (db, histories) = database();
    let mut searcher = Searcher::new(&db);
    let mut costed = 0;
    for h in &histories {
        assert_eq!(searcher.best(&db, h, None), full_scan(&db, h));
        assert!(!searcher.truncated());
        costed += searcher.costed();
    }
    eprintln!(
        "candidates costed per search: {} of {}",
        costed / histories.len(),
        db.frame_count()
    );
    let mut k = 0;
    c.bench_function("match 20000x16 pivot-bounded search", |b| {
        b.iter(|| {
            k = (k + 1) % histories.len();
            black_box(searcher.best(&db, &histories[k], None))
        })
    });
    let mut group = c.benchmark_group("reference");
    group.sample_size(10);
    group.bench_function("match 20000x16 full scan", |b| {
        b.iter(|| {
            k = (k + 1) % histories.len();
            black_box(full_scan(&db, &histories[k]))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
