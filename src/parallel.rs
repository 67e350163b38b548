//! How many worker threads a batched CPU loop uses, and which SIMD level it may use.

/// Worker threads for `n` independent items: one per `min_chunk` items, at most the machine's
/// parallelism (override with `VEC_TRAIN_THREADS`).
pub fn threads_for(n: usize, min_chunk: usize) -> usize {
    let max = max_threads();
    (n / min_chunk.max(1)).clamp(1, max)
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
