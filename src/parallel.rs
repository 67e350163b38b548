//! How many worker threads a batched CPU loop uses, and which SIMD level it may use.

/// Worker threads for `n` independent items: one per `min_chunk` items, at most the machine's
/// parallelism (override with `VEC_TRAIN_THREADS`).
pub fn threads_for(n: usize, min_chunk: usize) -> usize {
    let max = max_threads();
    (n / min_chunk.max(1)).clamp(1, max)
}

/// `f` over every item, the items split into one run of neighbours per worker thread
/// ([`threads_for`] with chunks of one), the results in the items' order. A panic in `f` panics
/// the caller, as it would one item after another.
pub fn map_chunked<T: Send, R: Send>(items: &mut [T], f: impl Fn(&mut T) -> R + Sync) -> Vec<R> {
    let threads = threads_for(items.len(), 1);
    if threads == 1 {
        return items.iter_mut().map(f).collect();
    }
    let per = items.len().div_ceil(threads);
    let f = &f;
    std::thread::scope(|s| {
        let handles: Vec<_> = items
            .chunks_mut(per)
            .map(|c| s.spawn(move || c.iter_mut().map(f).collect::<Vec<R>>()))
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    })
}

/// How the CPU is named where a GPU's adapter would be (`bench`, the run's opening line).
pub fn cpu_adapter_name(threads: usize) -> String {
    let plural = if threads == 1 { "" } else { "s" };
    format!("CPU ({threads} worker thread{plural})")
}

/// The machine's available parallelism, or `VEC_TRAIN_THREADS` if set, read once per process:
/// `available_parallelism` reads the cgroup files under /proc on every call, which cost a batched
/// env step a sizeable share of its time when asked per step.
pub fn max_threads() -> usize {
    static MAX: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *MAX.get_or_init(|| {
        std::env::var("VEC_TRAIN_THREADS")
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
            .filter(|&t| t > 0)
            .unwrap_or_else(|| {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            })
    })
}

/// Whether this x86-64 CPU has AVX2 and FMA (cached by std), for the multiversioned hot loops.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx2_fma() -> bool {
    std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
}

/// Whether this x86-64 CPU has AVX-512F (cached by std), for the hot loops' 512-bit versions.
#[cfg(target_arch = "x86_64")]
#[inline]
pub fn has_avx512f() -> bool {
    std::is_x86_feature_detected!("avx512f")
}

#[cfg(test)]
mod tests {
    /// Every item is visited once and the results keep the items' order, however many threads.
    #[test]
    fn map_chunked_keeps_the_order() {
        let mut items: Vec<u64> = (0..37).collect();
        let out = super::map_chunked(&mut items, |x| {
            *x += 1;
            *x * 10
        });
        assert_eq!(items, (1..38).collect::<Vec<u64>>());
        assert_eq!(out, (1..38).map(|x| x * 10).collect::<Vec<u64>>());
        assert!(super::map_chunked(&mut Vec::<u64>::new(), |x| *x).is_empty());
    }
}
