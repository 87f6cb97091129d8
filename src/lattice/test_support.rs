//! What the lattice's tests share (tests only): a team of threads in one
//! process, the members of a [`Team`] without MPI, for the bit-identity
//! tests of the shared generation and triangulation; and the test plates.

use super::generate::Team;
use super::geometry::{Cutout, Domain, Rect};
use std::sync::{Arc, Barrier, Mutex};

/// A team of threads in one process: sums through a shared buffer.
pub(crate) struct Threads {
    rank: usize,
    size: usize,
    barrier: Arc<Barrier>,
    acc: Arc<Mutex<(Vec<f64>, usize)>>,
    parts: Arc<Mutex<Vec<Vec<f64>>>>,
    mail: Arc<Mutex<Vec<Vec<Vec<f64>>>>>,
}

impl Threads {
    /// The `size` members of one team.
    pub(crate) fn team(size: usize) -> Vec<Threads> {
        let barrier = Arc::new(Barrier::new(size));
        let acc = Arc::new(Mutex::new((Vec::new(), 0)));
        let parts = Arc::new(Mutex::new(vec![Vec::new(); size]));
        let mail = Arc::new(Mutex::new(vec![vec![Vec::new(); size]; size]));
        (0..size)
            .map(|rank| Threads {
                rank,
                size,
                barrier: barrier.clone(),
                acc: acc.clone(),
                parts: parts.clone(),
                mail: mail.clone(),
            })
            .collect()
    }
}

impl Team for Threads {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn sum(&self, v: &mut [f64]) {
        {
            let mut a = self.acc.lock().unwrap();
            if a.0.len() != v.len() {
                a.0 = vec![0.0; v.len()];
            }
            for (s, x) in a.0.iter_mut().zip(v.iter()) {
                *s += *x;
            }
        }
        self.barrier.wait();
        v.copy_from_slice(&self.acc.lock().unwrap().0);
        if self.barrier.wait().is_leader() {
            self.acc.lock().unwrap().0.clear();
        }
        self.barrier.wait();
    }
    fn all(&self, ok: bool) -> bool {
        self.acc.lock().unwrap().1 += usize::from(!ok);
        self.barrier.wait();
        let all = self.acc.lock().unwrap().1 == 0;
        if self.barrier.wait().is_leader() {
            self.acc.lock().unwrap().1 = 0;
        }
        self.barrier.wait();
        all
    }
    fn gather(&self, mine: &[f64]) -> Vec<f64> {
        self.parts.lock().unwrap()[self.rank] = mine.to_vec();
        self.barrier.wait();
        let all = self.parts.lock().unwrap().concat();
        self.barrier.wait();
        all
    }
    fn gather_u32(&self, mine: &[u32]) -> Vec<u32> {
        // Ids below 2^32 are exact in f64.
        let wide: Vec<f64> = mine.iter().map(|&v| f64::from(v)).collect();
        self.gather(&wide).into_iter().map(|v| v as u32).collect()
    }
    fn exchange(&self, out: &[Vec<f64>]) -> Vec<Vec<f64>> {
        // mail[to][from]
        {
            let mut m = self.mail.lock().unwrap();
            for (to, v) in out.iter().enumerate() {
                m[to][self.rank] = v.clone();
            }
        }
        self.barrier.wait();
        let got = std::mem::take(&mut self.mail.lock().unwrap()[self.rank]);
        self.mail.lock().unwrap()[self.rank] = vec![Vec::new(); self.size];
        self.barrier.wait();
        got
    }
}

/// A 100 x 60 plate with a 20 x 20 hole in the middle.
pub(crate) fn plate_with_hole() -> Domain {
    Domain {
        outer: Rect::from_array([0.0, 0.0, 100.0, 60.0]),
        holes: vec![Cutout {
            name: "hole".into(),
            rect: Rect::from_array([40.0, 20.0, 60.0, 40.0]),
        }],
        notches: vec![],
    }
}

/// The unit plate of notched_tension: a notch 0.2 long and 0.02 wide from
/// the left edge at mid-height.
pub(crate) fn notched() -> Domain {
    Domain {
        outer: Rect::from_array([0.0, 0.0, 1.0, 1.0]),
        holes: vec![],
        notches: vec![Cutout {
            name: "notch".into(),
            rect: Rect::from_array([0.0, 0.49, 0.2, 0.51]),
        }],
    }
}

/// An n x n square of unit spacing: the boundary particles first
/// (counter-clockwise from the origin), then the interior ones; every
/// square of four is an exactly cocircular tie. Returns the particles, how
/// many are on the boundary, and the square.
pub(crate) fn square_grid(n: u32) -> (Vec<[f64; 2]>, usize, Domain) {
    let mut points = Vec::new();
    for k in 0..n {
        points.push([k as f64, 0.0]);
    }
    for k in 0..n {
        points.push([n as f64, k as f64]);
    }
    for k in 0..n {
        points.push([(n - k) as f64, n as f64]);
    }
    for k in 0..n {
        points.push([0.0, (n - k) as f64]);
    }
    let nb = points.len();
    for i in 1..n {
        for j in 1..n {
            points.push([i as f64, j as f64]);
        }
    }
    let d = Domain {
        outer: Rect::from_array([0.0, 0.0, n as f64, n as f64]),
        holes: vec![],
        notches: vec![],
    };
    (points, nb, d)
}
