//! `dlsm-plot`: draws curves from a CSV file `series,x,y[,note]` (one row
//! per point, grouped by `series`) as a PNG, for the studies in scripts/.
//!
//! Usage: dlsm-plot [--logx] [--logy] --title T --xlabel X --ylabel Y IN.csv OUT.png

use dlsm_petsc::io::plot::{plot, Scale, Series};
use std::process::exit;

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut logx, mut logy) = (false, false);
    let (mut title, mut xl, mut yl) = (String::new(), String::from("X"), String::from("Y"));
    let mut files = Vec::new();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--logx" => logx = true,
            "--logy" => logy = true,
            "--title" => title = args.next().unwrap_or_default(),
            "--xlabel" => xl = args.next().unwrap_or_default(),
            "--ylabel" => yl = args.next().unwrap_or_default(),
            _ => files.push(a),
        }
    }
    if files.len() != 2 {
        eprintln!("usage: dlsm-plot [--logx] [--logy] --title T --xlabel X --ylabel Y IN.csv OUT.png");
        exit(2);
    }
    let text = std::fs::read_to_string(&files[0]).unwrap_or_else(|e| {
        eprintln!("dlsm-plot: {}: {e}", files[0]);
        exit(2)
    });
    let mut names: Vec<String> = Vec::new();
    let mut data: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut notes = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (Some(name), Some(x), Some(y)) = (
            f.first(),
            f.get(1).and_then(|v| v.parse().ok()),
            f.get(2).and_then(|v| v.parse().ok()),
        ) else {
            eprintln!("dlsm-plot: {}: line {}: need series,x,y", files[0], k + 1);
            exit(2)
        };
        let si = names.iter().position(|n| n == name).unwrap_or_else(|| {
            names.push(name.to_string());
            data.push(Vec::new());
            names.len() - 1
        });
        data[si].push((x, y));
        if let Some(n) = f.get(3).filter(|n| !n.is_empty()) {
            notes.push((si, data[si].len() - 1, n.to_string()));
        }
    }
    let series: Vec<Series> = names
        .iter()
        .zip(&data)
        .map(|(n, xy)| Series { label: n, xy })
        .collect();
    let sc = |b: bool| if b { Scale::Log } else { Scale::Linear };
    let mut out = Vec::new();
    if let Err(e) = plot(&mut out, &title, &xl, &yl, &series, (sc(logx), sc(logy)), &notes) {
        eprintln!("dlsm-plot: {e}");
        exit(1);
    }
    if let Err(e) = std::fs::write(&files[1], out) {
        eprintln!("dlsm-plot: {}: {e}", files[1]);
        exit(1);
    }
}
