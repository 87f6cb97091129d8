//! Helpers for the integration tests: run the binary (under mpirun for more
//! than one rank) and read what it wrote.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub const BIN: &str = env!("CARGO_BIN_EXE_dlsm-petsc");

/// A fresh, empty output directory for one test.
pub fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    let _ = std::fs::remove_dir_all(d.with_file_name(format!("{name}.partial")));
    d
}

/// Runs scene `case` on `np` ranks with `args` into the fresh output
/// directory `name` (see [`out_dir`]); fails the test if the run fails, and
/// returns the directory.
pub fn run_case(np: usize, name: &str, case: &str, args: &[&str]) -> PathBuf {
    let d = out_dir(name);
    let out = d.to_str().unwrap().to_string();
    let mut a = vec!["-case", case];
    a.extend_from_slice(args);
    a.extend(["-out", out.as_str()]);
    run_ok(np, &a);
    d
}

/// Seconds after which a test run counts as hung and is killed (exit code
/// 124): a hang fails its test instead of stalling CI.
/// `DLSM_TEST_TIMEOUT` overrides.
pub fn timeout_seconds() -> u64 {
    std::env::var("DLSM_TEST_TIMEOUT")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(600)
}

/// The command that runs the program on `np` ranks under `timeout`, with
/// the environment variables `env` (mpirun passes them on to every rank).
pub fn command(np: usize, env: &[(&str, &str)]) -> Command {
    command_within(timeout_seconds(), np, env)
}

/// As [`command`] with a timeout of `secs`.
pub fn command_within(secs: u64, np: usize, env: &[(&str, &str)]) -> Command {
    // scripts/launch, as every script and `make run` start the program
    // (it passes DLSM_* variables on to every rank).
    assert!(
        env.iter().all(|(k, _)| k.starts_with("DLSM_")),
        "scripts/launch passes DLSM_* only"
    );
    let mut c = Command::new("timeout");
    c.args(["-k", "10", &secs.to_string()])
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/launch"))
        .arg(np.to_string())
        .arg(BIN)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .envs(env.iter().copied());
    c
}

/// Runs the program on `np` ranks with `args` (under a timeout: exit code
/// 124 means it hung).
pub fn run(np: usize, args: &[&str]) -> Output {
    run_env(np, args, &[])
}

/// As [`run`] with environment variables for every rank.
pub fn run_env(np: usize, args: &[&str], env: &[(&str, &str)]) -> Output {
    command(np, env)
        .args(args)
        .output()
        .expect("cannot start dlsm-petsc")
}

/// Runs the program on `np` ranks with `args` under coreutils' `timeout`, so
/// that a hang (a rank left waiting in a collective) fails the test instead
/// of stalling it: exit status 124 after `secs` seconds.
pub fn run_within(secs: u64, np: usize, args: &[&str]) -> Output {
    command_within(secs, np, &[])
        .args(args)
        .output()
        .expect("cannot start timeout / dlsm-petsc")
}

/// Runs and insists on success.
pub fn run_ok(np: usize, args: &[&str]) -> Output {
    let o = run(np, args);
    assert!(
        o.status.success(),
        "dlsm-petsc {args:?} on {np} ranks failed ({:?}):\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Reads a CSV file of numbers into rows keyed by the header.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().expect("number")).collect())
        .collect();
    (header, rows)
}

/// Displacements (ux, uy) per particle from particles.csv.
pub fn displacements(dir: &Path) -> Vec<[f64; 2]> {
    let (h, rows) = read_csv(&dir.join("particles.csv"));
    assert_eq!(h, ["id", "x", "y", "ux", "uy"]);
    rows.iter().map(|r| [r[3], r[4]]).collect()
}

/// Coordinates per particle from particles.csv.
pub fn coordinates(dir: &Path) -> Vec<[f64; 2]> {
    let (_, rows) = read_csv(&dir.join("particles.csv"));
    rows.iter().map(|r| [r[1], r[2]]).collect()
}

pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("valid JSON")
}

/// max_i |a_i - b_i| / max_i |b_i| over vector norms.
pub fn max_rel_diff(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    assert_eq!(a.len(), b.len());
    let num = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x[0] - y[0]).hypot(x[1] - y[1]))
        .fold(0.0, f64::max);
    let den = b.iter().map(|y| y[0].hypot(y[1])).fold(0.0, f64::max);
    num / den
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// One piece of a binary VTU file (appended data, raw or zlib-compressed,
/// UInt64 headers): the point count and the named arrays, decoded by their
/// declared type into f64, and the file's field data. Written independently
/// of the program's writer, from the VTK XML format description.
pub struct VtuPiece {
    pub n_points: usize,
    pub n_cells: usize,
    pub arrays: std::collections::BTreeMap<String, Vec<f64>>,
    pub field_data: std::collections::BTreeMap<String, f64>,
    pub compressed: bool,
}

pub fn read_binary_vtu(path: &Path) -> VtuPiece {
    use std::io::Read;
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let start = bytes
        .windows(29)
        .position(|w| w == b"<AppendedData encoding=\"raw\">")
        .expect("appended data");
    let head = String::from_utf8_lossy(&bytes[..start]).into_owned();
    assert!(head.contains("header_type=\"UInt64\"") && head.contains("byte_order=\"LittleEndian\""));
    let compressed = head.contains("compressor=\"vtkZLibDataCompressor\"");
    let data_at = start + bytes[start..].iter().position(|&b| b == b'_').unwrap() + 1;
    let attr = |tag: &str, name: &str| -> Option<String> {
        let k = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        Some(tag[k..k + tag[k..].find('"')?].to_string())
    };
    let u64_at = |p: usize| u64::from_le_bytes(bytes[p..p + 8].try_into().unwrap()) as usize;
    let mut field_data = std::collections::BTreeMap::new();
    if let (Some(a), Some(b)) = (head.find("<FieldData>"), head.find("</FieldData>")) {
        let mut rest = &head[a..b];
        while let Some(k) = rest.find("<DataArray ") {
            let tag = &rest[k..k + rest[k..].find('>').unwrap()];
            let value = &rest[k + tag.len() + 1..];
            let value = &value[..value.find('<').unwrap()];
            field_data.insert(attr(tag, "Name").unwrap(), value.trim().parse::<f64>().unwrap());
            rest = &rest[k + tag.len()..];
        }
    }
    let piece = &head[head.find("<Piece ").unwrap()..];
    let n_points = attr(piece, "NumberOfPoints").unwrap().parse().unwrap();
    let n_cells = attr(piece, "NumberOfCells").unwrap().parse().unwrap();
    let mut arrays = std::collections::BTreeMap::new();
    let mut rest = piece;
    let mut unnamed = 0;
    while let Some(k) = rest.find("<DataArray ") {
        let tag = &rest[k..k + rest[k..].find('>').unwrap()];
        rest = &rest[k + tag.len()..];
        let name = attr(tag, "Name").unwrap_or_else(|| {
            unnamed += 1;
            "Points".into()
        });
        let off: usize = attr(tag, "offset").unwrap().parse().unwrap();
        let p = data_at + off;
        // Raw: a byte count, then the bytes. zlib: block count, block
        // size, last partial block size, the compressed sizes, the blocks.
        let raw: Vec<u8> = if compressed {
            let nb = u64_at(p);
            let mut at = p + 8 * (3 + nb);
            let mut out = Vec::new();
            for k in 0..nb {
                let c = u64_at(p + 8 * (3 + k));
                flate2::read::ZlibDecoder::new(&bytes[at..at + c])
                    .read_to_end(&mut out)
                    .unwrap();
                at += c;
            }
            let (bs, last) = (u64_at(p + 8), u64_at(p + 16));
            assert_eq!(out.len(), if last == 0 { nb * bs } else { (nb - 1) * bs + last });
            out
        } else {
            let n = u64_at(p);
            bytes[p + 8..p + 8 + n].to_vec()
        };
        let values: Vec<f64> = match attr(tag, "type").unwrap().as_str() {
            "Float64" => raw
                .chunks(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect(),
            "Int64" => raw
                .chunks(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap()) as f64)
                .collect(),
            "UInt32" => raw
                .chunks(4)
                .map(|c| u32::from_le_bytes(c.try_into().unwrap()) as f64)
                .collect(),
            "UInt8" => raw.iter().map(|&b| b as f64).collect(),
            t => panic!("unexpected type {t}"),
        };
        // Point and cell arrays of the same name (damage): the cell one
        // is known as NAME@cell.
        let key = if arrays.contains_key(&name) {
            format!("{name}@cell")
        } else {
            name
        };
        arrays.insert(key, values);
    }
    assert!(unnamed <= 1);
    VtuPiece {
        n_points,
        n_cells,
        arrays,
        field_data,
        compressed,
    }
}

/// Starts the program on 1 rank with `args` writing to `out`, waits until
/// its checkpoint (in `out`.partial, where a running job writes) records a
/// step (or event) of at least `min_step`, kills it there and returns that
/// step. Fails if the run ends first or no checkpoint appears in `secs`.
pub fn kill_after_checkpoint(args: &[&str], out: &Path, min_step: u64, secs: u64) -> u64 {
    let mut child = Command::new(BIN)
        .args(args)
        .args(["-out", out.to_str().unwrap()])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let cp = Path::new(&format!("{}.partial", out.display())).join("checkpoint.json");
    let t0 = std::time::Instant::now();
    let killed_at = loop {
        // A checkpoint being replaced may be read half-written: try again.
        if let Ok(v) = std::fs::read_to_string(&cp)
            .map_err(|_| ())
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).map_err(|_| ()))
        {
            let step = v["step"].as_u64().unwrap();
            if step >= min_step {
                child.kill().unwrap();
                break step;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run finished before it could be killed"
        );
        assert!(t0.elapsed().as_secs() < secs, "no checkpoint appeared");
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    let _ = child.wait();
    assert!(
        !out.join("summary.json").exists(),
        "a killed run leaves no result"
    );
    // It may have written a later checkpoint between the read and the kill.
    std::fs::read_to_string(&cp)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["step"].as_u64())
        .unwrap_or(killed_at)
}

/// summary.json's fracture.broken_order: (step or event, bond).
pub fn broken_order(dir: &Path) -> Vec<(u64, u64)> {
    summary(dir)["fracture"]["broken_order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_u64().unwrap(), p[1].as_u64().unwrap()))
        .collect()
}
