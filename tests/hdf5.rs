//! Whole-lattice output at scale (issue 16): result.h5, written by every
//! rank through PETSc's parallel HDF5 viewer without gathering, with
//! result.xmf for ParaView; particles.csv only up to -csv_max_particles.
//! The file is read back with HDF5's own h5dump (Debian's hdf5-tools),
//! apart from the program; VTK's XDMF reader was run on result.xmf by hand
//! (scripts/check_vtk.py's venv: same points, bonds and values).
mod common;
use common::*;
use std::collections::BTreeSet;
use std::path::Path;

/// The values of dataset `name` of `file` (h5dump, 17 digits).
fn dataset(file: &Path, name: &str) -> Vec<f64> {
    let o = std::process::Command::new("h5dump")
        .args(["-d", name, "-y", "-w", "0", "-m", "%.17g"])
        .arg(file)
        .output()
        .expect("h5dump (Debian package hdf5-tools, installed by make deps)");
    assert!(
        o.status.success(),
        "h5dump {name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let data = &text[text.find("DATA {").expect("DATA") + 6..];
    let data = &data[..data.find('}').unwrap()];
    data.split([',', '\n', ' '])
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().unwrap())
        .collect()
}

/// On 1, 2 and 3 ranks: every particle once, its coordinates and
/// displacement those of particles.csv (17 digits there, so equal to the
/// last bit); the bonds, as pairs of lattice ids, the same set on every
/// rank count and as many as summary.json's n_bonds; displacements equal
/// across rank counts to solver tolerance (rtol 1e-10).
/// The same in the distributed layout (each rank's part numbers its own
/// particles; the ids written are the lattice's).
#[test]
fn hdf5_result_matches_particles_csv_on_1_2_3_ranks() {
    let mut bond_sets = Vec::new();
    let mut disp = Vec::new();
    let layouts: [&[&str]; 2] = [&[], &["-lattice_layout", "distributed"]];
    for (ranks, layout) in [1, 2, 3].into_iter().flat_map(|r| layouts.map(|l| (r, l))) {
        let mut args = vec!["-hdf5", "-ksp_rtol", "1e-10"];
        args.extend_from_slice(layout);
        let d = run_case(
            ranks,
            &format!("hdf5_np{ranks}{}", layout.len()),
            "square_hole",
            &args,
        );
        let h5 = d.join("result.h5");
        let xmf = std::fs::read_to_string(d.join("result.xmf")).unwrap();
        assert!(xmf.contains("result.h5:/bonds") && xmf.contains("GeometryType=\"XY\""));
        // The shapes and types result.xmf declares are the file's.
        let n = summary(&d)["n_particles"].as_u64().unwrap();
        let nb = summary(&d)["n_bonds"].as_u64().unwrap();
        let header = String::from_utf8_lossy(
            &std::process::Command::new("h5dump")
                .arg("-H")
                .arg(&h5)
                .output()
                .unwrap()
                .stdout,
        )
        .into_owned();
        for (set, ty, dims) in [
            ("bonds", "H5T_STD_I32LE", format!("{nb} 2")),
            ("coordinates", "H5T_IEEE_F64LE", format!("{n} 2")),
            ("displacement", "H5T_IEEE_F64LE", format!("{n} 3")),
            ("particle_id", "H5T_STD_I32LE", format!("{n} 1")),
        ] {
            let at = header
                .find(&format!("DATASET \"{set}\""))
                .unwrap_or_else(|| panic!("{set}: {header}"));
            let block = &header[at..at + header[at..].find('}').unwrap() + 1];
            let shape = format!("( {} )", dims.replace(' ', ", "));
            assert!(block.contains(ty) && block.contains(&shape), "{set}: {block}");
            assert!(
                xmf.contains(&format!("Dimensions=\"{dims}\"")) && xmf.contains(&format!("result.h5:/{set}")),
                "{set} in result.xmf"
            );
        }
        let (ids, xy, u, bonds) = (
            dataset(&h5, "/particle_id"),
            dataset(&h5, "/coordinates"),
            dataset(&h5, "/displacement"),
            dataset(&h5, "/bonds"),
        );
        let (_, rows) = read_csv(&d.join("particles.csv"));
        assert_eq!(ids.len(), rows.len());
        let mut seen = vec![false; rows.len()];
        for (k, &id) in ids.iter().enumerate() {
            let r = &rows[id as usize];
            assert!(!seen[id as usize], "particle {id} twice");
            seen[id as usize] = true;
            assert_eq!([xy[2 * k], xy[2 * k + 1]], [r[1], r[2]], "particle {id}");
            assert_eq!(
                [u[3 * k], u[3 * k + 1], u[3 * k + 2]],
                [r[3], r[4], 0.0],
                "particle {id}"
            );
        }
        let set: BTreeSet<(u32, u32)> = bonds
            .chunks(2)
            .map(|b| {
                let (i, j) = (ids[b[0] as usize] as u32, ids[b[1] as usize] as u32);
                (i.min(j), i.max(j))
            })
            .collect();
        assert_eq!(set.len() as u64, summary(&d)["n_bonds"].as_u64().unwrap());
        assert_eq!(set.len(), bonds.len() / 2, "a bond twice");
        bond_sets.push(set);
        disp.push(displacements(&d));
    }
    assert!(bond_sets.iter().all(|s| *s == bond_sets[0]));
    for u in &disp[1..] {
        assert!(max_rel_diff(u, &disp[0]) < 1e-6);
    }
}

/// Above -csv_max_particles (here 1000, below square_hole's 2215) a run
/// writes result.h5 and result.xmf instead of particles.csv, and says so.
#[test]
fn large_lattices_get_hdf5_instead_of_csv() {
    let d = out_dir("hdf5_no_csv");
    let o = run_ok(
        2,
        &[
            "-case",
            "square_hole",
            "-csv_max_particles",
            "1000",
            "-out",
            d.to_str().unwrap(),
        ],
    );
    assert!(!d.join("particles.csv").exists());
    assert!(d.join("result.h5").is_file() && d.join("result.xmf").is_file());
    assert!(d.join("line_top.csv").is_file(), "the line files stay");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("no particles.csv") && out.contains("result.xmf"),
        "{out}"
    );
    assert_eq!(dataset(&d.join("result.h5"), "/particle_id").len(), 2215);
}
