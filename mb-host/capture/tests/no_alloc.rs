//! The capture core's per-frame path allocates nothing: a counting global allocator watches
//! 100 000 frames (with periodic polls: block sealing, RTC syncs, flushes) after warm-up.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

use mb_capture::capture::{host_config_text, host_header, Recording, RecordingSetup};
use mb_capture::socket::{self, Received};
use mb_firmware::recorder::SplitPolicy;
use mb_log::RtcAnchor;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn per_frame_path_does_not_allocate() {
    let tmp = tempfile::tempdir().unwrap();
    let setup = RecordingSetup {
        dir: tmp.path().join("logs"),
        header: host_header("vcan0", 500_000),
        config_text: host_config_text("vcan0", "", "software"),
        split: SplitPolicy {
            max_bytes: 1 << 30,
            max_duration_us: 0,
        },
        filters: vec![],
    };
    let start = RtcAnchor {
        unix_us: 1_760_000_000_000_000,
        mono_us: 1_000_000,
        valid: true,
    };
    let mut rec = Recording::start(&setup, None, start).unwrap();
    let frame = |i: u64| Received {
        frame: socket::frame(0x100 + (i % 0x600) as u32, (i % 9) as u8, [i as u8; 8]),
        software_ns: None,
        hardware_ns: None,
        kernel_drops: (i / 50_000) as u32,
    };
    let mut t = start.mono_us;
    let feed = |rec: &mut Recording, from: u64, to: u64, t: &mut u64| {
        for i in from..to {
            *t += 125;
            rec.on_frame(*t, &frame(i));
            rec.poll(*t, start.unix_us + (*t - start.mono_us) as i64);
        }
    };
    feed(&mut rec, 0, 20_000, &mut t);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    feed(&mut rec, 20_000, 120_000, &mut t);
    let allocations = ALLOCATIONS.load(Ordering::Relaxed) - before;
    let stats = rec.stop(t);
    assert_eq!(stats.frames_logged, 120_000);
    assert_eq!(stats.kernel_drops, 2, "the drop counter path ran too");
    assert_eq!(allocations, 0, "allocations in 100 000 frames");
}
