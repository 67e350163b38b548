//! How the process takes its memory from the kernel (glibc on Linux; elsewhere these do
//! nothing): large temporaries kept for reuse, and the replay buffers on huge pages. Both matter
//! because a page fault costs far more on these virtual machines than the arithmetic around it.

/// Keep freed memory in the process's heap (glibc only; elsewhere nothing to do). By default
/// glibc maps large blocks afresh and hands freed heap tops back to the kernel; the learner's
/// temporaries (candle allocates every op's output, hundreds of KB each for `--batch-seeds`
/// stacks) then page-fault on each of thousands of updates, which cost more than the updates'
/// arithmetic. Raising both thresholds (M_MMAP_THRESHOLD to glibc's 64-bit maximum) keeps those
/// blocks for reuse; the replay buffers stay above it and are still mapped on their own. Call
/// before any other thread starts.
pub fn keep_freed_memory() {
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
pub fn huge_zeroed<T: Copy + Default>(n: usize) -> Vec<T> {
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

/// Refuse work that needs at least `need` bytes when the machine has less available: one clear
/// line (`what` gives what needs it and what to lower) instead of an allocation that aborts the
/// process or a kernel that kills it once the pages are touched. Callers pass a lower bound of
/// what the work allocates, so only work that cannot fit is refused (at nine tenths of what is
/// available, leaving room for everything not counted).
pub fn ensure_fits(need: u64, what: impl FnOnce() -> (String, String)) -> anyhow::Result<()> {
    if let Some(avail) = available_bytes() {
        if need > avail / 10 * 9 {
            let (subject, hint) = what();
            anyhow::bail!(
                "{subject} needs at least {:.1} GB of memory, more than the {:.1} GB available; \
                 {hint}",
                need as f64 / 1e9,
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
