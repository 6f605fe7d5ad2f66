//! The real-time loop allocates nothing in steady state: the whole pipeline (simulated capture
//! threads, frame pool, synchronizer, tracker with its helper thread, motion prior, output
//! thread writing JSON lines to a real file) runs on the default rig for 600 frame sets after
//! a 60-frame-set warm-up, under a global allocator that counts every allocation and free of
//! every thread. Run it alone with `cargo test alloc`.
//!
//! Set RIGTRACK_ALLOC_TRACE=1 to print a backtrace of the first few counted allocations.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

struct Counting;

static ARMED: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);
static FREES: AtomicU64 = AtomicU64::new(0);
static TRACE: AtomicBool = AtomicBool::new(false);
static TRACED: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static IN_TRACE: Cell<bool> = const { Cell::new(false) };
}

fn counted(counter: &AtomicU64) {
    if !ARMED.load(Ordering::Relaxed) {
        return;
    }
    counter.fetch_add(1, Ordering::Relaxed);
    if TRACE.load(Ordering::Relaxed) && TRACED.fetch_add(1, Ordering::Relaxed) < 5 {
        // Capturing a backtrace allocates: the flag keeps that from recursing.
        let _ = IN_TRACE.try_with(|t| {
            if !t.replace(true) {
                eprintln!("{}", std::backtrace::Backtrace::force_capture());
                t.set(false);
            }
        });
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator, which upholds
// GlobalAlloc's contract; the counting beside it only touches atomics and a thread-local
// flag, and allocates nothing itself (except a trace, which is guarded against recursion).
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        counted(&ALLOCS);
        // SAFETY: forwarded with the caller's layout, as the caller promised it is valid.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        counted(&ALLOCS);
        // SAFETY: as for alloc.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        counted(&ALLOCS);
        // SAFETY: `ptr` came from this allocator (so from System) with `layout`.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        counted(&FREES);
        // SAFETY: `ptr` came from this allocator (so from System) with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

const WARM_UP: u64 = 60;
const MEASURED: u64 = 600;

#[test]
fn zero_alloc_in_the_steady_state_loop() {
    TRACE.store(
        std::env::var_os("RIGTRACK_ALLOC_TRACE").is_some(),
        Ordering::Relaxed,
    );
    let rig = rig_config::default_rig().expect("the default rig");
    // The embedded default's walk, long enough for the warm-up, the measured frame sets and any
    // skipped to keep up.
    let choice = rigtrack::motion::select::MotionChoice {
        duration: 20.0,
        ..Default::default()
    };
    let (walk, _) = rigtrack::motion::select::rig_motion(&rig, &choice).expect("the walk");
    let world = std::sync::Arc::new(
        rigtrack::capture::sim::SimWorld::new(&rig, &walk).expect("the simulated rig"),
    );
    let sources = rigtrack::capture::open_rig_sources(&rig, Some(&world)).expect("sources");
    let dir = tempfile::tempdir().expect("temp dir");
    let poses = dir.path().join("poses.jsonl");
    let mut options = rigtrack::pipeline::RunOptions::new(&rig);
    options.outputs = vec![rig_config::OutputSink::JsonLines(poses.clone())];
    options.frames = Some(WARM_UP + MEASURED);
    options.on_frame_set = Some(Box::new(|k| {
        if k == WARM_UP {
            ARMED.store(true, Ordering::SeqCst);
        } else if k == WARM_UP + MEASURED {
            ARMED.store(false, Ordering::SeqCst);
        }
    }));
    let summary = rigtrack::pipeline::run(&rig, sources, options).expect("the run");
    ARMED.store(false, Ordering::SeqCst);
    let (allocs, frees) = (ALLOCS.load(Ordering::SeqCst), FREES.load(Ordering::SeqCst));
    assert_eq!(
        summary.frame_sets,
        WARM_UP + MEASURED,
        "{}",
        summary.to_text()
    );
    // The loop really ran: poses were tracked and written to the file.
    assert!(
        summary.counts.tracked + summary.counts.degraded >= MEASURED,
        "{}",
        summary.to_text()
    );
    let written = std::fs::read_to_string(&poses).expect("the pose file");
    assert!(
        written
            .lines()
            .filter(|l| l.contains("\"type\":\"pose\""))
            .count() as u64
            >= WARM_UP + MEASURED - 5,
        "{}",
        summary.to_text()
    );
    assert_eq!(
        (allocs, frees),
        (0, 0),
        "allocations and frees in {MEASURED} steady-state frame sets (RIGTRACK_ALLOC_TRACE=1 shows where)\n{}",
        summary.to_text()
    );
}
