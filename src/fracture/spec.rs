//! What the fracture effect is asked to do: the criterion that sets each
//! bond's limit, the breaking policy, the stencil update and the load
//! stepping (read from the scene's `[fracture]` table).

/// Which overloaded bonds break before the step is solved again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BreakPolicy {
    /// Only the most overloaded bond (largest u_n / strength; ties by bond id).
    MostOverloaded,
    /// Every overloaded bond at once.
    All,
}

/// How the load is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Equal displacement steps from 0 to the scene's values; at each step
    /// the overloaded bonds break (one or all at a time) until none is.
    Steps,
    /// Event by event (sequentially linear): the load is scaled so that
    /// exactly one bond, the most critical, reaches its limit; it breaks,
    /// and the next event's load follows from the damaged lattice (lower
    /// where the crack runs unstably: the load path snaps back, and each
    /// break dissipates what it releases at criticality). Ends when the
    /// next break would need more than the scene's full load.
    Events,
}

/// What a broken bond does to its neighbours' strain stencils.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StencilUpdate {
    /// Bonds whose stencil used a triangle with a broken edge fall back to
    /// their intact triangle (or to a central spring): the crack separates.
    Crack,
    /// Only the broken bond is deleted; other stencils still reach across.
    Delete,
}

/// Per-bond strength from a Weibull distribution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weibull {
    /// Weibull modulus m (> 0): larger is less scatter.
    pub modulus: f64,
    /// Seed of the draw.
    pub seed: u64,
}

/// What sets each bond's limit normal deformation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Criterion {
    /// The paper's: one limit gamma_t (m) for every bond, u_n > gamma_t
    /// breaks it (`fracture.gamma_t`, `-gamma_t`).
    Stretch(f64),
    /// From the fracture energy G_f (MPa m = MN/m): each bond's limit
    /// follows from G_f, its length, area share and normal spring, so that
    /// a unit of straight crack costs G_f whatever h (docs/FRACTURE.md;
    /// `fracture.fracture_energy`, `-fracture_energy`).
    Energy(f64),
}

/// How each solve of a fracture run is done (`fracture.solver`,
/// `-fracture_solver`). Both give the same breaks in the same order. On 2
/// ranks, time per solve iterative over direct was 0.54-0.58 at 2.6e3
/// particles, 1.03-1.30 from 1e4 to 4e4 and 1.32 at 1.6e5
/// (scripts/fracture_solver_bench.py; docs/FRACTURE_ENERGY.md, "Direct
/// against iterative re-solves"). The default stays the elastic solve's
/// until the direct solver's memory is measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FractureSolver {
    /// The elastic solve's choice: CG + GAMG from the last solution, the
    /// preconditioner reused for up to `pc_reuse` solves; MUMPS where
    /// k_s < 0 somewhere (CG needs a positive definite matrix).
    Iterative,
    /// MUMPS LDL^T, factored again after every change of the matrix; its
    /// analysis (ordering, symbolic factorization) is kept, since the
    /// in-place updates keep the nonzero pattern. No iterations to follow a
    /// break, so its cost does not depend on how much a break changed.
    Direct,
}

impl FractureSolver {
    /// The name in scenes, options and summary.json.
    pub fn name(self) -> &'static str {
        match self {
            FractureSolver::Iterative => "iterative",
            FractureSolver::Direct => "direct",
        }
    }
}

/// Settings of the fracture effect.
#[derive(Debug, Clone, PartialEq)]
pub struct FractureSpec {
    /// What sets each bond's limit normal deformation.
    pub criterion: Criterion,
    /// With the energy criterion: scale the limits so that the lattice's
    /// measured toughness is sqrt(G_f E') (`fracture.calibrate`,
    /// `-fracture_calibrate`; default on).
    pub calibrate: bool,
    /// How the load is applied.
    pub control: Control,
    /// Number of equal load steps from 0 to the full prescribed values
    /// (steps control).
    pub steps: usize,
    /// Breaking policy.
    pub policy: BreakPolicy,
    /// Stencil update after a break.
    pub stencils: StencilUpdate,
    /// Heterogeneous strength, if any (mean: the bond's limit).
    pub weibull: Option<Weibull>,
    /// Checkpoint every N steps (0: never).
    pub checkpoint_every: usize,
    /// At most this many ParaView frames (0: none), spread over the run.
    pub frames: usize,
    /// The boundary part whose displacement and reaction go to load.csv.
    pub load_part: String,
    /// Reuse the preconditioner for at most this many solves.
    pub pc_reuse: usize,
    /// Direct or iterative solves (`fracture.solver`, `-fracture_solver`).
    pub solver: FractureSolver,
    /// Re-assemble the whole matrix after each break instead of updating it
    /// in place (for measuring what the in-place update saves).
    pub full_reassembly: bool,
}
