//! Shared by the CPU benches (cpu_speed, fleet), which build without the GPU and so do not
//! use `common`: their numeric arguments and the median of their timings.

/// The numbers after `--` on the bench's command line, in order; other words are skipped.
pub fn numeric_args() -> Vec<usize> {
    std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect()
}

/// The median of `v` (the upper one of an even count), sorting `v`.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}
