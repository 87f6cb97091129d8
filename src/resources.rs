//! Will the run fit? The memory a run needs, estimated from the scene before
//! anything is built, against what this node (and this process) may use, so
//! that a run too big for the machine is refused with the estimate and the
//! largest h that fits, instead of dying in the allocator.
//!
//! The model is measured (docs/PERFORMANCE.md, peak resident memory per
//! stage on square_hole and beam_bending, 1e4 to 4e6 particles, 1 and 2
//! ranks): every rank holds the whole lattice until assembly (about 400
//! bytes per particle at 1e6, taken here as 600), the matrix and the CG +
//! GAMG set-up add about 1.3 KB per particle shared over the ranks (taken as
//! 1.7 KB), MUMPS LDL^T about 6.2 KB (taken as 6.5 KB), a fracture run keeps
//! the unconstrained matrix and the whole displacement on every rank (taken
//! as 1 KB per particle per rank plus 2.8 KB shared); every rank starts with
//! about 100 MB of MPI and PETSc (taken as 120 MB). The estimate is meant to
//! err high by up to about a third, never low by much.

use crate::lattice::Structure;

/// Bytes per particle that every rank holds (the replicated lattice).
const PER_RANK_BYTES: f64 = 600.0;
/// The distributed layout (`-lattice_layout distributed`): bytes per
/// particle of the whole lattice that every rank holds (since each rank
/// generates only its share, next to nothing: the boundary particles), and
/// the lattice's bytes the ranks share. Fitted to the peaks measured at 4e6
/// particles on 2 and 8 ranks (5705 and 1443 MB on the largest rank:
/// about 0 and 2840 bytes with GAMG's), rounded up.
const DISTRIBUTED_BYTES: (f64, f64) = (20.0, 1300.0);
/// Bytes per particle that the ranks share: CG + GAMG.
const SHARED_GAMG_BYTES: f64 = 1700.0;
/// Bytes per particle that the ranks share: MUMPS LDL^T.
const SHARED_MUMPS_BYTES: f64 = 6500.0;
/// Fracture: bytes per particle on every rank, and shared (replicated
/// layout). In the distributed layout a rank's crack state is its part's,
/// so both are shared: 2223 bytes per particle per rank measured on 2
/// ranks at 4e4-1.6e5 particles (the slope of the resident peaks, 146.6
/// and 407.4 MB), against 3420 estimated.
const FRACTURE_BYTES: (f64, f64) = (1000.0, 2800.0);
/// Bytes of MPI and PETSc per rank before any lattice.
const BASE_BYTES: f64 = 120e6;

/// What the run will need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Need {
    /// Particles the lattice will have (estimated from area and h).
    pub particles: f64,
    /// Bytes every rank needs at its peak.
    pub bytes_per_rank: f64,
    /// Bytes per particle on every rank and shared over the ranks.
    per_particle: (f64, f64),
}

/// Area per particle of a structure, in units of h^2 (measured: 1.00-1.02
/// for the Poisson-disc sets a and c, sqrt(3)/2 for the triangular b and d;
/// taken slightly smaller, so that the count errs high).
fn area_per_particle(structure: Structure) -> f64 {
    match structure {
        Structure::A | Structure::C => 0.95,
        Structure::B | Structure::D => 0.85,
    }
}

/// The need of a generated lattice of material area `area` at spacing `h`
/// on `ranks` ranks.
pub fn need(area: f64, h: f64, structure: Structure, ranks: usize, direct: bool, fracture: bool) -> Need {
    need_in(area, h, structure, ranks, direct, fracture, false)
}

/// [`need`], in the distributed lattice layout if `distributed`.
pub fn need_in(
    area: f64,
    h: f64,
    structure: Structure,
    ranks: usize,
    direct: bool,
    fracture: bool,
    distributed: bool,
) -> Need {
    let particles = area / (area_per_particle(structure) * h * h);
    let lattice = if distributed {
        DISTRIBUTED_BYTES
    } else {
        (PER_RANK_BYTES, 0.0)
    };
    let (mut own, mut shared) = (
        lattice.0,
        lattice.1
            + if direct {
                SHARED_MUMPS_BYTES
            } else {
                SHARED_GAMG_BYTES
            },
    );
    if fracture && distributed {
        shared += FRACTURE_BYTES.0 + FRACTURE_BYTES.1;
    } else if fracture {
        own += FRACTURE_BYTES.0;
        shared += FRACTURE_BYTES.1;
    }
    Need {
        particles,
        bytes_per_rank: BASE_BYTES + particles * (own + shared / ranks as f64),
        per_particle: (own, shared),
    }
}

impl Need {
    /// The most particles for which a rank needs at most `bytes`.
    pub fn particles_within(&self, bytes: f64, ranks: usize) -> f64 {
        ((bytes - BASE_BYTES) / (self.per_particle.0 + self.per_particle.1 / ranks as f64)).max(0.0)
    }
}

/// What this process may use: the node's available memory for each of the
/// ranks on it, and this process's address-space limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Available {
    /// Bytes of memory on this node for each of its ranks.
    pub bytes_per_rank: f64,
    /// Where the node's figure comes from.
    pub source: String,
    /// `ulimit -v` (RLIMIT_AS) room above the current virtual size, if set.
    pub address_space_room: Option<f64>,
}

fn kib_field(text: &str, key: &str) -> Option<f64> {
    text.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse::<f64>().ok())
        .map(|k| k * 1024.0)
}

/// Reads what this node and process allow (Linux /proc and cgroups; on
/// other systems nothing is known and nothing is refused).
pub fn available(ranks_on_node: usize) -> Option<Available> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let mut bytes = kib_field(&meminfo, "MemAvailable:")?;
    let mut source = "MemAvailable of /proc/meminfo".to_string();
    // A cgroup limit (v2, then v1) below it wins.
    let cgroup = std::fs::read_to_string("/sys/fs/cgroup/memory.max")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .map(|max| {
            let used = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
                .ok()
                .and_then(|v| v.trim().parse::<f64>().ok())
                .unwrap_or(0.0);
            (max - used, "the cgroup limit memory.max")
        })
        .or_else(|| {
            std::fs::read_to_string("/sys/fs/cgroup/memory/memory.limit_in_bytes")
                .ok()
                .and_then(|v| v.trim().parse::<f64>().ok())
                .map(|max| (max, "the cgroup limit memory.limit_in_bytes"))
        });
    if let Some((room, what)) = cgroup {
        if room < bytes {
            bytes = room.max(0.0);
            source = what.to_string();
        }
    }
    let address_space_room = std::fs::read_to_string("/proc/self/limits")
        .ok()
        .and_then(|l| {
            l.lines()
                .find(|l| l.starts_with("Max address space"))
                .and_then(|l| l.split_whitespace().nth(3))
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map(|limit| {
            let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
            limit - kib_field(&status, "VmSize:").unwrap_or(0.0)
        });
    Some(Available {
        bytes_per_rank: bytes / ranks_on_node.max(1) as f64,
        source: format!("{source}, shared by {ranks_on_node} rank(s) on this node"),
        address_space_room,
    })
}

/// Why the run does not fit, if it does not: a message with the estimate,
/// what is available and the largest h that fits.
pub fn check(need: &Need, avail: &Available, h: f64, ranks: usize) -> std::result::Result<(), String> {
    let gb = |b: f64| b / 1e9;
    let mut limit = (avail.bytes_per_rank, avail.source.clone());
    if let Some(room) = avail.address_space_room {
        if room < limit.0 {
            limit = (
                room,
                "the address-space limit (ulimit -v) above this process's current size".into(),
            );
        }
    }
    if need.bytes_per_rank <= limit.0 {
        return Ok(());
    }
    let fit = need.particles_within(limit.0, ranks);
    let advice = if fit > 0.0 {
        format!(
            "the largest h that fits is about {:.3e} (about {:.2e} particles)",
            h * (need.particles / fit).sqrt() * 1.01,
            fit
        )
    } else {
        "not even an empty run fits".to_string()
    };
    Err(format!(
        "not enough memory: about {:.2e} particles at h = {h} need about {:.2} GB per rank on {ranks} rank(s), but {:.2} GB per rank are available ({}); {advice}, or run on more nodes (skip this check with -memory_check false)",
        need.particles,
        gb(need.bytes_per_rank),
        gb(limit.0),
        limit.1
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the measured peaks (docs/PERFORMANCE.md, square_hole, 1e6
    /// particles, GAMG): 1.73 KB per particle on 1 rank, 2.94 KB summed
    /// over 2 ranks. The estimate must not fall below them and stay within
    /// 60 % above.
    #[test]
    fn estimate_brackets_the_measured_peaks() {
        let area = 100.0 * 100.0 - 40.0 * 40.0;
        let h = (area / 1.001e6f64).sqrt();
        for (ranks, measured) in [(1usize, 1732.0), (2, 2937.0)] {
            let n = need(area, h, Structure::C, ranks, false, false);
            let per_particle = n.bytes_per_rank * ranks as f64 / 1.001e6;
            assert!(
                per_particle >= measured && per_particle <= 1.6 * measured,
                "{ranks} ranks: estimate {per_particle} B/particle against measured {measured}"
            );
        }
    }

    /// The distributed layout's estimate against its measured peaks
    /// (docs/PERFORMANCE.md, "The generation per rank": square_hole, the
    /// largest rank's peak resident memory): at least the measured, at
    /// most 1.35 times it.
    #[test]
    fn distributed_estimate_brackets_the_measured_peaks() {
        let area = 100.0 * 100.0 - 40.0 * 40.0;
        for (h, ranks, measured) in [
            (0.04535, 2usize, 5705e6),
            (0.04535, 8, 1443e6),
            (0.0343, 2, 9887e6),
        ] {
            let n = need_in(area, h, Structure::C, ranks, false, false, true);
            assert!(
                n.bytes_per_rank >= measured && n.bytes_per_rank <= 1.35 * measured,
                "h {h}, {ranks} ranks: estimate {} against measured {measured}",
                n.bytes_per_rank
            );
        }
    }

    /// Fracture in the distributed layout: notched_tension (structure c,
    /// the energy criterion, 2 ranks) peaked at 146.6 and 407.4 MB on the
    /// largest rank at h = 0.005 and 0.0025 (docs/PERFORMANCE.md); the
    /// estimate is above and within 2x, and at fixed N it falls like 1/p
    /// (8 ranks at most 0.3x of 2 at 1e8 particles), where the replicated
    /// layout's per-rank crack arrays would keep it near 0.45x.
    #[test]
    fn distributed_fracture_estimate_brackets_the_measured_peaks() {
        let area = 1.0 - 0.2 * 0.02;
        for (h, measured) in [(0.005, 146.6e6), (0.0025, 407.4e6)] {
            let n = need_in(area, h, Structure::C, 2, false, true, true);
            assert!(
                n.bytes_per_rank >= measured && n.bytes_per_rank <= 2.0 * measured,
                "h {h}: estimate {} against measured {measured}",
                n.bytes_per_rank
            );
        }
        let h = (area / 1e8f64).sqrt();
        let at = |p| need_in(area, h, Structure::C, p, false, true, true).bytes_per_rank;
        assert!(at(8) <= 0.3 * at(2), "{} against {}", at(8), at(2));
    }

    #[test]
    fn refusal_names_the_largest_h_that_fits() {
        let n = need(8400.0, 0.01, Structure::C, 2, false, false);
        let avail = Available {
            bytes_per_rank: 4e9,
            source: "test".into(),
            address_space_room: None,
        };
        let msg = check(&n, &avail, 0.01, 2).unwrap_err();
        assert!(msg.contains("largest h that fits"), "{msg}");
        // The h it names fits.
        let h: f64 = msg
            .split("about ")
            .nth(3)
            .and_then(|s| s.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no h in {msg}"));
        let n2 = need(8400.0, h, Structure::C, 2, false, false);
        assert!(check(&n2, &avail, h, 2).is_ok(), "h = {h} does not fit");
        assert!(h > 0.01);
    }
}
