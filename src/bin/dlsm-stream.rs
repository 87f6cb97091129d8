//! `dlsm-stream`: a STREAM-like triad `a = b + s c` on arrays far larger
//! than the caches; prints the best bandwidth of 10 passes in GB/s (24 bytes
//! moved per element: two loads, one store). Run one copy per core (e.g.
//! under mpirun) to measure what several ranks share.
//!
//! Usage: `dlsm-stream [MEGA_ELEMENTS]` (default 20, i.e. 2e7 doubles per array)

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|v| v.parse().ok()).unwrap_or(20) * 1_000_000;
    let (mut a, b, c) = (vec![0.0f64; n], vec![1.0f64; n], vec![2.0f64; n]);
    let s = 3.0;
    let mut best = f64::INFINITY;
    for _ in 0..10 {
        let t = std::time::Instant::now();
        for ((x, y), z) in a.iter_mut().zip(&b).zip(&c) {
            *x = y + s * z;
        }
        std::hint::black_box(&mut a);
        best = best.min(t.elapsed().as_secs_f64());
    }
    assert!(a.iter().all(|&v| v == 7.0), "triad result");
    println!("{:.3}", 24.0 * n as f64 / best / 1e9);
}
