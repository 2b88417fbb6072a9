//! What a view allocates: nothing, once its memory is made. A counting allocator, this test binary's own.
// The allocator trait is unsafe to implement; this one only counts and hands every call to the system's.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use vpush_env::{frame_seed, MoveOutcome, Setup, SetupConfig};
use vpush_map::DepthImage;

/// Counts the allocations of the thread that asks ([`count_allocations`]), and passes every call on.
struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn note_allocation() {
    // `try_with`: a thread being torn down has no locals, and its allocations are not counted.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is the system allocator's, with the caller's layout and pointer.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The allocations `f` makes on this thread.
fn count_allocations<T>(f: impl FnOnce() -> T) -> (T, usize) {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|on| on.set(true));
    let out = f();
    COUNTING.with(|on| on.set(false));
    (out, ALLOCATIONS.with(Cell::get))
}

#[test]
fn a_view_after_the_first_allocates_nothing_to_render_and_integrate() {
    // One thread, as `vpush map` runs with `RAYON_NUM_THREADS=1`: the render's bands and the frame's steps run
    // on the caller's thread, where the allocator counts them.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    pool.install(|| {
        let setup = Setup::new(SetupConfig::default()).expect("setup");
        let scene = setup.sample_scene(1_000_001).expect("scene");
        let renderer = setup.renderer(&scene).expect("renderer");
        let arm = setup.arm(&scene);
        let k = *renderer.intrinsics();
        let mut map = setup.new_map().expect("map");
        map.prepare_frames(&k);
        let mut image = DepthImage::blank(k.width, k.height, true).expect("image");
        let poses = setup.views_3p();
        let moves = arm.move_through(poses, 7).expect("moves");
        let mut counts = Vec::new();
        for (i, (outcome, joints)) in moves.into_iter().enumerate() {
            assert!(matches!(outcome, MoveOutcome::Reached { .. }), "view {i}");
            let robot = arm.robot_capsules(&joints);
            let pose = setup.camera().world_from_camera(&poses[i]).expect("pose");
            let (_, rendering) = count_allocations(|| {
                renderer
                    .capture_into(&pose, &robot, frame_seed(7, i), &mut image)
                    .expect("renders")
            });
            let (_, integrating) =
                count_allocations(|| map.integrate(&image, &k, &pose).expect("integrates"));
            counts.push((rendering, integrating));
        }
        assert!(
            counts[1..].iter().all(|&n| n == (0, 0)),
            "allocations per view (render, integrate): {counts:?}"
        );
    });
}
