//! The peer's right-hand side allocates nothing (a counting global allocator).

use ris_peer::check::{SplitMix, random_state};
use ris_peer::peer::PeerModel;
use ris_peer::runs::system;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The system allocator, counting allocations.
struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is forwarded unchanged to the system allocator
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: the caller's contract is passed on as it is
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_peer_rhs_does_not_allocate() {
    for n in [1, 2, 4, 8] {
        let peer = PeerModel::new(&system(n)).unwrap();
        let mut rng = SplitMix::new(n as u64);
        let states: Vec<Vec<f64>> = (0..50)
            .map(|_| random_state(&mut rng, peer.bearings.len()))
            .collect();
        let mut dx = vec![0.0; peer.n_states()];
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        for x in &states {
            peer.rhs(x, [1.0, -0.5], &mut dx);
        }
        assert_eq!(ALLOCATIONS.load(Ordering::SeqCst), before, "N = {n}");
    }
}
