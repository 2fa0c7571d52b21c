//! Timing helpers of the benchmark examples.

use std::path::Path;
use std::time::Instant;

use socialteach_types::Rgb8Image;

/// Median and 90th percentile.
#[allow(dead_code)] // not every example uses it
pub fn stats(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v[v.len() / 2], v[(v.len() * 9 / 10).min(v.len() - 1)])
}

/// Milliseconds since `t`.
pub fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// The first argument as a count of runs (at least 1), else `default`.
#[allow(dead_code)] // not every example uses it
pub fn runs(default: usize) -> usize {
    std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
        .max(1)
}

/// The 640 x 480 test frame with two people.
#[allow(clippy::unwrap_used)]
#[allow(dead_code)] // not every example uses it
pub fn two_people() -> Rgb8Image {
    socialteach_formats::images::read_rgb(
        Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/data/two-people.png"
        )),
        None,
    )
    .unwrap()
}
