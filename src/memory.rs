//! How the process takes its memory from the kernel (glibc on Linux; elsewhere these do
//! nothing): large temporaries kept for reuse, the replay buffers on huge pages, and freed replay
//! buffers kept for the next run of the process. All three matter because a page fault costs far
//! more on these virtual machines than the arithmetic around it.

use std::any::Any;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Mutex;

/// Keep freed memory in the process's heap (glibc only; elsewhere nothing to do). By default
/// glibc maps large blocks afresh and hands freed heap tops back to the kernel; the learner's
/// temporaries (candle allocates every op's output, hundreds of KB each for `--batch-seeds`
/// stacks) then page-fault on each of thousands of updates, which cost more than the updates'
/// arithmetic. Raising both thresholds (M_MMAP_THRESHOLD to glibc's 64-bit maximum) keeps those
/// blocks for reuse; the replay buffers stay above it and are still mapped on their own. Call
/// before any other thread starts. Also turns on the keeping of freed replay buffers
/// ([`keep_for_reuse`]).
pub fn keep_freed_memory() {
    REUSE.store(true, Ordering::Relaxed);
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        extern "C" {
            fn mallopt(param: i32, value: i32) -> i32;
        }
        const M_TRIM_THRESHOLD: i32 = -1;
        const M_MMAP_THRESHOLD: i32 = -3;
        // SAFETY: mallopt only changes allocator parameters; called from the CLI's main thread
        // before any allocation-heavy work or other thread.
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 32 << 20);
            mallopt(M_TRIM_THRESHOLD, 1 << 30);
        }
    }
}

/// A zeroed vector of `n` elements whose pages the kernel backs with transparent huge pages
/// where it allows them (`madvise(MADV_HUGEPAGE)` before the first touch). A replay buffer is
/// hundreds of MB written once and then read at random: with 4 KB pages its first fill costs a
/// page fault per 4 KB and every sample a TLB miss; with 2 MB pages, 512 times fewer of both.
/// A vector of the same type and length kept by [`keep_for_reuse`] is taken instead, zeroed
/// again; a request no kept vector fits frees them all (the process has moved on to buffers of
/// another shape).
pub fn huge_zeroed<T: Copy + Default + Send + 'static>(n: usize) -> Vec<T> {
    if let Some(mut v) = KEPT.take::<T>(n) {
        v.fill(T::default());
        return v;
    }
    let v = vec![T::default(); n];
    #[cfg(target_os = "linux")]
    {
        extern "C" {
            fn madvise(addr: *mut std::ffi::c_void, len: usize, advice: i32) -> i32;
        }
        const MADV_HUGEPAGE: i32 = 14;
        const HUGE: usize = 2 << 20;
        let (start, bytes) = (v.as_ptr() as usize, std::mem::size_of_val(v.as_slice()));
        // The whole huge pages inside the allocation (madvise wants an aligned start).
        let first = start.next_multiple_of(HUGE);
        let end = (start + bytes) / HUGE * HUGE;
        if end > first {
            // SAFETY: the range lies inside `v`'s allocation; MADV_HUGEPAGE changes how the
            // kernel backs it, not its contents (zero either way). A refusal is harmless.
            unsafe {
                madvise(first as *mut std::ffi::c_void, end - first, MADV_HUGEPAGE);
            }
        }
    }
    v
}

/// Whether freed replay buffers are kept ([`keep_freed_memory`] turns it on; a library user
/// such as the Python package gets its memory back at once).
static REUSE: AtomicBool = AtomicBool::new(false);
/// The process's freed replay buffers.
static KEPT: Kept = Kept::new();
/// Smaller vectors are not worth keeping: they are a few pages.
const KEEP_MIN_BYTES: usize = 1 << 20;

/// Keep a freed replay-sized vector for the next [`huge_zeroed`] of its type and length. Memory
/// freed to the kernel on these virtual machines goes back to the host within seconds, and the
/// first touch of fresh memory then costs far more than the copies into it (BENCHMARKS.md, "Many
/// seeds in one process"): a sweep's next run, or next batch of runs, would pay that again for
/// buffers of the very same shape. Only with [`keep_freed_memory`]; otherwise `v` is freed.
pub fn keep_for_reuse<T: Send + 'static>(v: Vec<T>) {
    if REUSE.load(Ordering::Relaxed) {
        KEPT.put(v);
    }
}

/// Freed vectors, each a `Vec<T>` boxed with its type, and their bytes.
struct Kept {
    vecs: Mutex<Vec<Box<dyn Any + Send>>>,
    bytes: AtomicU64,
}

impl Kept {
    const fn new() -> Self {
        Self {
            vecs: Mutex::new(Vec::new()),
            bytes: AtomicU64::new(0),
        }
    }

    fn put<T: Send + 'static>(&self, v: Vec<T>) {
        let bytes = std::mem::size_of_val(v.as_slice());
        if bytes < KEEP_MIN_BYTES {
            return;
        }
        if let Ok(mut vecs) = self.vecs.lock() {
            vecs.push(Box::new(v));
            self.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
        }
    }

    /// A kept `Vec<T>` of length `n`, if there is one; when there is none, every kept vector is
    /// freed, since the buffers being made now will not fit them either.
    fn take<T: Send + 'static>(&self, n: usize) -> Option<Vec<T>> {
        if n.saturating_mul(std::mem::size_of::<T>()) < KEEP_MIN_BYTES {
            return None;
        }
        let mut vecs = self.vecs.lock().ok()?;
        let found = vecs
            .iter()
            .position(|b| b.downcast_ref::<Vec<T>>().is_some_and(|v| v.len() == n));
        let Some(i) = found else {
            vecs.clear();
            self.bytes.store(0, Ordering::Relaxed);
            return None;
        };
        let v = *vecs.swap_remove(i).downcast::<Vec<T>>().ok()?;
        let bytes = std::mem::size_of_val(v.as_slice()) as u64;
        self.bytes.fetch_sub(bytes, Ordering::Relaxed);
        Some(v)
    }
}

/// Refuse work that needs at least `need` bytes when the machine has less available: one clear
/// line (`what` gives what needs it and what to lower) instead of an allocation that aborts the
/// process or a kernel that kills it once the pages are touched. Callers pass a lower bound of
/// what the work allocates, so only work that cannot fit is refused (at nine tenths of what is
/// available, leaving room for everything not counted).
pub fn ensure_fits(need: u64, what: impl FnOnce() -> (String, String)) -> anyhow::Result<()> {
    // Kept replay buffers are free to the next run: it takes them over.
    if let Some(avail) = available_bytes().map(|a| a + KEPT.bytes.load(Ordering::Relaxed)) {
        // A tenth is left to the rest of the process and the system.
        let usable = avail / 10 * 9;
        if need > usable {
            let (subject, hint) = what();
            anyhow::bail!(
                "{subject} needs at least {:.1} GB of memory, more than the {:.1} GB it may use \
                 (90 % of the {:.1} GB available); {hint}",
                need as f64 / 1e9,
                usable as f64 / 1e9,
                avail as f64 / 1e9
            );
        }
    }
    Ok(())
}

/// Memory the kernel can still give this process without swapping (`MemAvailable` of
/// /proc/meminfo), if it says.
pub fn available_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kept vector comes back for its own type and length only, and a request nothing fits
    /// frees what is kept.
    #[test]
    fn kept_vectors_are_taken_by_type_and_length() {
        let kept = Kept::new();
        let n = KEEP_MIN_BYTES / 4 + 3;
        let v = vec![7.0f32; n];
        let at = v.as_ptr();
        kept.put(v);
        kept.put(vec![1u8; 16]);
        assert_eq!(
            kept.bytes.load(Ordering::Relaxed),
            4 * n as u64,
            "tiny ones are not kept"
        );
        let w: Vec<f32> = kept.take(n).expect("the f32 vector of that length");
        assert_eq!((w.as_ptr(), w.len()), (at, n));
        assert_eq!(kept.bytes.load(Ordering::Relaxed), 0);
        kept.put(w);
        assert!(
            kept.take::<u32>(n).is_none(),
            "another type is not handed an f32 vector"
        );
        assert!(
            kept.take::<f32>(n).is_none(),
            "the miss freed everything kept"
        );
        assert_eq!(kept.bytes.load(Ordering::Relaxed), 0);
    }

    /// What `huge_zeroed` takes from the process's keep is zero again.
    #[test]
    fn a_reused_buffer_is_zeroed() {
        REUSE.store(true, Ordering::Relaxed);
        let n = KEEP_MIN_BYTES / 4 + 5;
        let mut v = huge_zeroed::<u32>(n);
        v.fill(9);
        keep_for_reuse(v);
        let w = huge_zeroed::<u32>(n);
        assert_eq!(w.len(), n);
        assert!(w.iter().all(|&x| x == 0));
    }
}
