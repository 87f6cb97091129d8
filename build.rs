//! Generates the PETSc FFI bindings with bindgen and checks that Debian's
//! PETSc is configured the way the code assumes (32-bit PetscInt, real double
//! scalars). Fails with a message that says what to install or fix.

use std::env;
use std::fs;
use std::path::{Path, PathBuf};

/// PETSc functions the binding layer calls. Keeping an allowlist keeps the
/// generated file small (about a thousand lines instead of 27,000).
const FUNCTIONS: &[&str] = &[
    "PetscInitialize",
    "PetscFinalize",
    "PetscGetVersion",
    "PetscLogStageRegister",
    "PetscLogStageGetId",
    "PetscLogStagePush",
    "PetscLogStagePop",
    "PetscErrorMessage",
    "PetscPushErrorHandler",
    "PetscPopErrorHandler",
    "PetscReturnErrorHandler",
    "PetscTraceBackErrorHandler",
    "PetscOptionsGetString",
    "PetscOptionsGetReal",
    "PetscOptionsGetInt",
    "PetscOptionsGetBool",
    "PetscOptionsHasName",
    "PetscOptionsHasHelp",
    "PetscOptionsGetAll",
    "PetscOptionsAllUsed",
    "PetscOptionsLeft",
    "PetscOptionsSetValue",
    "PetscOptionsInsertString",
    "VecCreateMPI",
    "VecSetBlockSize",
    "VecDestroy",
    "VecDuplicate",
    "VecCopy",
    "VecSet",
    "VecSetValues",
    "VecAssemblyBegin",
    "VecAssemblyEnd",
    "VecGetArray",
    "VecRestoreArray",
    "VecGetArrayRead",
    "VecRestoreArrayRead",
    "VecGetOwnershipRange",
    "VecGetLocalSize",
    "VecGetSize",
    "VecNorm",
    "VecDot",
    "VecAXPY",
    "VecScale",
    "VecAYPX",
    "VecScatterCreateToZero",
    "VecScatterCreateToAll",
    "VecScatterCreate",
    "VecScatterBegin",
    "VecScatterEnd",
    "VecScatterDestroy",
    "MatCreate",
    "MatSetSizes",
    "MatSetBlockSize",
    "MatSetType",
    "MatSetFromOptions",
    "MatXAIJSetPreallocation",
    "MatCreateMPIAIJWithSplitArrays",
    "MatCreateSeqAIJWithArrays",
    "MatSetBlockSizes",
    "PetscContainerCreate",
    "PetscContainerSetPointer",
    "PetscContainerSetUserDestroy",
    "PetscContainerDestroy",
    "PetscObjectCompose",
    "MatSetOption",
    "MatSetValues",
    "MatAssemblyBegin",
    "MatAssemblyEnd",
    "MatMult",
    "MatGetOwnershipRange",
    "MatGetInfo",
    "MatZeroRowsColumns",
    "MatGetDiagonal",
    "MatDuplicate",
    "MatCopy",
    "MatDestroy",
    "MatSetNearNullSpace",
    "MatGetInertia",
    "MatNullSpaceCreateRigidBody",
    "MatNullSpaceDestroy",
    "KSPCreate",
    "KSPDestroy",
    "KSPSetOperators",
    "KSPSetType",
    "KSPGetType",
    "KSPGetPC",
    "KSPSetTolerances",
    "KSPSetNormType",
    "KSPSetFromOptions",
    "KSPSetOptionsPrefix",
    "KSPSetUp",
    "KSPSetReusePreconditioner",
    "KSPSetInitialGuessNonzero",
    "KSPSetComputeSingularValues",
    "KSPComputeExtremeSingularValues",
    "KSPSolve",
    "KSPGetConvergedReason",
    "KSPGetIterationNumber",
    "KSPGetResidualNorm",
    "PCSetType",
    "PCGetType",
    "PCFactorSetMatSolverType",
    "PCFactorGetMatSolverType",
    "PCFactorGetMatrix",
    "PCSetUp",
    "PetscViewerCreate",
    "PetscViewerSetType",
    "PetscViewerFileSetMode",
    "PetscViewerFileSetName",
    "PetscViewerDestroy",
    "PetscObjectSetName",
    "VecView",
    "ISCreateGeneral",
    "ISSetBlockSize",
    "ISView",
    "ISDestroy",
    "ISGetLocalSize",
    "ISGetIndices",
    "ISRestoreIndices",
    "MatPartitioningCreate",
    "MatPartitioningSetAdjacency",
    "MatPartitioningSetNParts",
    "MatPartitioningSetType",
    "MatPartitioningApply",
    "MatPartitioningDestroy",
];

const TYPES: &[&str] = &[
    "PetscInt",
    "PetscScalar",
    "PetscReal",
    "PetscBool",
    "PetscErrorCode",
    "InsertMode",
    "ScatterMode",
    "NormType",
    "MatOption",
    "MatAssemblyType",
    "MatInfoType",
    "MatInfo",
    "MatDuplicateOption",
    "MatStructure",
    "KSPConvergedReason",
    "KSPNormType",
    "PetscErrorType",
    "PetscLogStage",
    "PetscViewer",
    "PetscFileMode",
    "PetscCopyMode",
    "IS",
    "MatPartitioning",
];

const VARS: &[&str] = &[
    "PETSC_COMM_WORLD",
    "PETSCVIEWERHDF5",
    "MATPARTITIONINGPTSCOTCH",
    "FILE_MODE_WRITE",
    "KSPConvergedReasons",
    "KSPCG",
    "KSPGMRES",
    "KSPPREONLY",
    "PCGAMG",
    "PCLU",
    "PCCHOLESKY",
    "MATSOLVERMUMPS",
    "MATAIJ",
    "PETSC_DECIDE",
    "PETSC_DETERMINE",
    "PETSC_DEFAULT",
];

fn fail(msg: &str) -> ! {
    eprintln!("\n*** dlsm-petsc build: {msg}\n");
    panic!("{msg}");
}

/// Reads petscconf.h and refuses configurations the code was not written for.
fn check_petsc_configuration(include_dirs: &[PathBuf]) {
    let conf = include_dirs
        .iter()
        .map(|d| d.join("petscconf.h"))
        .find(|p| p.exists())
        .unwrap_or_else(|| {
            fail("petscconf.h not found in PETSc's include path: is petsc-dev installed? (make deps)")
        });
    let text =
        fs::read_to_string(&conf).unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", conf.display())));
    let defined = |name: &str| {
        text.lines()
            .any(|l| l.split_whitespace().take(2).eq(["#define", name]))
    };
    if defined("PETSC_USE_64BIT_INDICES") {
        fail(&format!(
            "{} defines PETSC_USE_64BIT_INDICES; dlsm-petsc assumes 32-bit PetscInt (Debian's petsc-dev)",
            conf.display()
        ));
    }
    if !defined("PETSC_USE_REAL_DOUBLE") {
        fail(&format!(
            "{} does not define PETSC_USE_REAL_DOUBLE; dlsm-petsc assumes double-precision reals",
            conf.display()
        ));
    }
    if defined("PETSC_USE_COMPLEX") {
        fail(&format!(
            "{} defines PETSC_USE_COMPLEX; dlsm-petsc needs the real PETSc build (petsc3.18-x86_64-linux-gnu-real)",
            conf.display()
        ));
    }
    if !defined("PETSC_HAVE_MUMPS") {
        println!(
            "cargo:warning=PETSc was built without MUMPS: the direct solver for k_s < 0 will not be available"
        );
    }
    println!("cargo:rerun-if-changed={}", conf.display());
}

/// Debian's DejaVu Sans (package fonts-dejavu-core), the plots' font.
const PLOT_FONT: &str = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// Copies the plots' TrueType font into OUT_DIR, where src/io/plot embeds it
/// (`include_bytes!`): the binaries draw text without fonts on the machine
/// they run on. `DLSM_PLOT_FONT=FILE.ttf` picks another font.
fn embed_plot_font(out: &Path) {
    println!("cargo:rerun-if-env-changed=DLSM_PLOT_FONT");
    let src = env::var("DLSM_PLOT_FONT").unwrap_or_else(|_| PLOT_FONT.to_string());
    println!("cargo:rerun-if-changed={src}");
    let bytes = fs::read(&src).unwrap_or_else(|e| {
        fail(&format!(
            "cannot read the plots' font {src} ({e}); install fonts-dejavu-core (make deps) \
             or set DLSM_PLOT_FONT to a .ttf file"
        ))
    });
    // TrueType (0x00010000 or 'true') or OpenType ('OTTO') magic.
    if !(bytes.starts_with(&[0, 1, 0, 0]) || bytes.starts_with(b"true") || bytes.starts_with(b"OTTO")) {
        fail(&format!("{src} is not a TrueType/OpenType font file"));
    }
    let dst = out.join("plot_font.ttf");
    fs::write(&dst, bytes).unwrap_or_else(|e| fail(&format!("cannot write {}: {e}", dst.display())));
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=PKG_CONFIG_PATH");

    // The source revision, for -version and the summaries (none outside a
    // git checkout, e.g. from a source tarball).
    let rev = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=DLSM_GIT_REVISION={rev}");
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    // The METIS the metis crate links (use-system: Debian's libmetis-dev),
    // from its header, for summary.json's provenance.
    let metis = ["/usr/include/metis.h", "/usr/local/include/metis.h"]
        .iter()
        .find_map(|p| std::fs::read_to_string(p).ok())
        .and_then(|h| {
            let field = |name: &str| {
                h.lines().find_map(|l| {
                    l.strip_prefix("#define ")?
                        .trim()
                        .strip_prefix(name)?
                        .trim()
                        .parse::<u32>()
                        .ok()
                })
            };
            Some(format!(
                "{}.{}.{}",
                field("METIS_VER_MAJOR")?,
                field("METIS_VER_MINOR")?,
                field("METIS_VER_SUBMINOR")?
            ))
        })
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=DLSM_METIS_VERSION={metis}");

    let petsc = pkg_config::Config::new()
        .atleast_version("3.18")
        .probe("PETSc")
        .unwrap_or_else(|e| {
            fail(&format!(
                "pkg-config cannot find PETSc >= 3.18 ({e}); install petsc-dev and pkg-config (make deps)"
            ))
        });
    // PETSc's .pc file does not carry MPI's include directory; take it from
    // MPI's own .pc file (include path only, rsmpi links libmpi).
    let mpi = pkg_config::Config::new()
        .cargo_metadata(false)
        .probe("mpi")
        .unwrap_or_else(|e| {
            fail(&format!(
                "pkg-config cannot find mpi ({e}); install libopenmpi-dev (make deps)"
            ))
        });

    check_petsc_configuration(&petsc.include_paths);

    let out = PathBuf::from(env::var("OUT_DIR").expect("OUT_DIR set by cargo"));
    embed_plot_font(&out);
    let mut builder = bindgen::Builder::default()
        .header_contents("wrapper.h", "#include <petscksp.h>\n")
        .prepend_enum_name(false)
        .default_enum_style(bindgen::EnumVariation::Consts)
        .layout_tests(false)
        .derive_default(true)
        .blocklist_type("MPI_Comm")
        .blocklist_type("ompi_communicator_t")
        .blocklist_type("ompi_communicator_t_.*");
    for f in FUNCTIONS {
        builder = builder.allowlist_function(f);
    }
    for t in TYPES {
        builder = builder.allowlist_type(t);
    }
    for v in VARS {
        builder = builder.allowlist_var(v);
    }
    // Enum constants are emitted with their type when the type is allowed;
    // the constants we use by name come along with these patterns.
    builder = builder.allowlist_var("(MAT|KSP|NORM|INSERT|ADD|SCATTER|PETSC|VEC)_[A-Z0-9_]+");
    for dir in petsc.include_paths.iter().chain(mpi.include_paths.iter()) {
        builder = builder.clang_arg(format!("-I{}", dir.display()));
    }
    let bindings = builder.generate().unwrap_or_else(|e| {
        fail(&format!(
            "bindgen could not parse petscksp.h ({e}); is libclang-dev installed? (make deps)"
        ))
    });
    let file = out.join("petsc_bindings.rs");
    bindings
        .write_to_file(&file)
        .unwrap_or_else(|e| fail(&format!("cannot write {}: {e}", file.display())));
    let _ = Path::new(&file);
}
