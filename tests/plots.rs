//! The pictures end to end: `dlsm-plot` (CSV to PNG or SVG, as the study
//! scripts call it), its errors and exit codes, and `-plot_load` to SVG.
mod common;
use common::*;
use std::path::Path;
use std::process::{Command, Output};

const PLOT: &str = env!("CARGO_BIN_EXE_dlsm-plot");

fn plot(args: &[&str]) -> Output {
    Command::new(PLOT).args(args).output().expect("dlsm-plot runs")
}

fn png_size(path: &Path) -> (u32, u32) {
    let f = std::fs::File::open(path).unwrap();
    let r = png::Decoder::new(std::io::BufReader::new(f)).read_info().unwrap();
    let i = r.info();
    (i.width, i.height)
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

const CSV: &str = "series,x,y,note\nDLSM paper,8,0.018,h = 8\nDLSM paper,4,0.014,h = 4\nFEM P2,8,0.0022,\nFEM P2,4,0.0009,\n";

#[test]
fn dlsm_plot_writes_png_and_svg() {
    let d = out_dir("plots_ok");
    let csv = write(&d, "conv.csv", CSV);
    let png = d.join("conv.png");
    let o = plot(&[
        "--logx",
        "--logy",
        "--title",
        "Convergence: beam, ν = 0.2",
        "--xlabel",
        "spacing h (m)",
        "--ylabel",
        "Err",
        &csv,
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(png_size(&png), (900, 600));
    let svg = d.join("conv.svg");
    let o = plot(&[
        "--title",
        "Convergence: beam, ν = 0.2",
        "--xlabel",
        "spacing h (m)",
        &csv,
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = std::fs::read_to_string(&svg).unwrap();
    for t in [
        "Convergence: beam, ν = 0.2",
        "spacing h (m)",
        "DLSM paper",
        "FEM P2",
        "h = 8",
    ] {
        assert!(s.contains(t), "the SVG lacks '{t}'");
    }
}

#[test]
fn dlsm_plot_bad_input_names_the_problem_and_fails() {
    let d = out_dir("plots_bad");
    let out = d.join("x.png");
    let out = out.to_str().unwrap();
    let missing = d.join("missing.csv");
    let o = plot(&[missing.to_str().unwrap(), out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.csv"), "{}", stderr(&o));
    let bad = write(&d, "bad.csv", "series,x,y\na,1,2\na,1,two\n");
    let o = plot(&[&bad, out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.csv: line 3"), "{}", stderr(&o));
    let empty = write(&d, "empty.csv", "series,x,y\n");
    let o = plot(&[&empty, out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("no data rows"), "{}", stderr(&o));
    let o = plot(&["--logz", &bad, out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("unknown option --logz"), "{}", stderr(&o));
    let o = plot(&[&bad, out, "--title"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--title needs a value"), "{}", stderr(&o));
    // Good input, an output that cannot be written: exit 1, naming it.
    let good = write(&d, "good.csv", CSV);
    let nowhere = d.join("no/such/dir/x.png");
    let o = plot(&[&good, nowhere.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no/such/dir/x.png"), "{}", stderr(&o));
    assert!(!Path::new(out).exists(), "nothing written on bad input");
}

#[test]
fn plot_load_draws_svg_with_mixed_case_units() {
    let d = out_dir("plots_load");
    let a = write(
        &d,
        "load.csv",
        "step,top_displacement,reaction_force,broken_bonds\n1,0.001,0.8,0\n2,0.002,1.6,0\n3,0.003,0.1,9\n",
    );
    let svg = d.join("load.svg");
    let spec = format!("{a}:crack stencils");
    let o = run(1, &["-plot_load", &spec, "-plot_out", svg.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = std::fs::read_to_string(&svg).unwrap();
    for t in [
        "reaction (MN)",
        "top displacement (m)",
        "crack stencils",
        "Load–displacement",
    ] {
        assert!(s.contains(t), "the SVG lacks '{t}'");
    }
}
