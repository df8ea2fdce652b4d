//! Helpers the benchmarks share: timing, peak memory, the `--vertices N` argument.

#![allow(dead_code)]

pub use std::time::Instant;

/// The median of some timings.
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// Runs `f` `runs` times; returns the median time (s) and the last result.
pub fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        last = Some(f());
        times.push(t.elapsed().as_secs_f64());
    }
    (median(times), last.expect("at least one run"))
}

/// The process's peak resident memory (MB), from /proc on Linux.
pub fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).map(str::to_string))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|k| k.parse::<f64>().ok()))
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// `--vertices N` from the command line (default 1,000,000).
pub fn vertices_arg() -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == "--vertices")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000)
}

/// Total size of the files below `p`.
pub fn dir_size(p: &std::path::Path) -> u64 {
    std::fs::read_dir(p).map_or(0, |es| {
        es.flatten()
            .map(
                |e| if e.path().is_dir() { dir_size(&e.path()) } else { e.metadata().map_or(0, |m| m.len()) },
            )
            .sum()
    })
}

/// The rib's true shape with fragments 4 to 6 turned `deg` degrees about the fracture between
/// fragments 3 and 4 (two teams' restorations that differ in one joint).
pub fn turned_rib(r: &relic::demo::Rib, deg: f64) -> relic::mesh::Mesh {
    let first = r.ground_truth.fragments[3].vertex_range[0] as usize;
    let pivot = r.ground_truth.fragments[3].axis_points[0];
    let (s, c) = (deg.to_radians().sin(), deg.to_radians().cos());
    r.truth
        .map_positions(|i, p| {
            if i < first {
                return p;
            }
            let (x, y) = (f64::from(p[0]) - pivot[0], f64::from(p[1]) - pivot[1]);
            [(pivot[0] + c * x - s * y) as f32, (pivot[1] + s * x + c * y) as f32, p[2]]
        })
        .expect("turned")
}
