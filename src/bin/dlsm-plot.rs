//! `dlsm-plot`: draws curves from a CSV file `series,x,y[,note]` (a header
//! line, then one row per point, grouped by `series`) as a PNG, or an SVG
//! when the output name ends in `.svg`, for the studies in scripts/.
//!
//! Usage: dlsm-plot [--logx] [--logy] [--title T] [--xlabel X] [--ylabel Y] IN.csv OUT.png|OUT.svg
//!
//! Exit codes: 0 written, 1 the picture could not be written, 2 bad
//! arguments or input (the message names the file and line).

use dlsm_petsc::io::plot::{plot, Format, Plot, Scale, Series};
use std::path::Path;
use std::process::exit;

const USAGE: &str =
    "usage: dlsm-plot [--logx] [--logy] [--title T] [--xlabel X] [--ylabel Y] IN.csv OUT.png|OUT.svg";

/// Stops with `msg` on stderr and exit code `code`.
fn die(code: i32, msg: &str) -> ! {
    eprintln!("dlsm-plot: {msg}");
    exit(code)
}

/// The curves of a `series,x,y[,note]` file: names, points, notes.
type Curves = (Vec<String>, Vec<Vec<(f64, f64)>>, Vec<(usize, usize, String)>);

/// Reads `text` (the contents of `file`); the error names the file and line.
fn parse(file: &str, text: &str) -> Result<Curves, String> {
    let mut names: Vec<String> = Vec::new();
    let mut data: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut notes = Vec::new();
    for (k, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|v| v.trim().parse::<f64>().ok());
        let (Some(name), Some(x), Some(y)) = (f.first(), num(1), num(2)) else {
            return Err(format!(
                "{file}: line {}: need series,x,y[,note] with numbers x and y: '{line}'",
                k + 1
            ));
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
    if data.is_empty() {
        return Err(format!(
            "{file}: no data rows (a header line, then series,x,y rows)"
        ));
    }
    Ok((names, data, notes))
}

fn main() {
    let mut args = std::env::args().skip(1);
    let (mut logx, mut logy) = (false, false);
    let (mut title, mut xl, mut yl) = (String::new(), String::from("x"), String::from("y"));
    let mut files = Vec::new();
    while let Some(a) = args.next() {
        let mut value = |opt: &str| {
            args.next()
                .unwrap_or_else(|| die(2, &format!("{opt} needs a value\n{USAGE}")))
        };
        match a.as_str() {
            "--logx" => logx = true,
            "--logy" => logy = true,
            "--title" => title = value("--title"),
            "--xlabel" => xl = value("--xlabel"),
            "--ylabel" => yl = value("--ylabel"),
            "-h" | "--help" => {
                println!("{USAGE}");
                return;
            }
            o if o.starts_with("--") => die(2, &format!("unknown option {o}\n{USAGE}")),
            _ => files.push(a),
        }
    }
    if files.len() != 2 {
        die(
            2,
            &format!(
                "need an input CSV and an output file, got {}\n{USAGE}",
                files.len()
            ),
        );
    }
    let text = std::fs::read_to_string(&files[0]).unwrap_or_else(|e| die(2, &format!("{}: {e}", files[0])));
    let (names, data, notes) = parse(&files[0], &text).unwrap_or_else(|e| die(2, &e));
    let series: Vec<Series> = names
        .iter()
        .zip(&data)
        .map(|(n, xy)| Series { label: n, xy })
        .collect();
    let sc = |b: bool| if b { Scale::Log } else { Scale::Linear };
    let out_path = Path::new(&files[1]);
    let mut out = Vec::new();
    let p = Plot {
        title: &title,
        xlabel: &xl,
        ylabel: &yl,
        series: &series,
        scales: (sc(logx), sc(logy)),
        notes: &notes,
    };
    if let Err(e) = plot(&mut out, Format::from_path(out_path), &p) {
        die(1, &format!("{}: {e}", files[1]));
    }
    if let Err(e) = std::fs::write(out_path, out) {
        die(1, &format!("{}: {e}", files[1]));
    }
}

#[cfg(test)]
mod tests {
    use super::parse;

    #[test]
    fn rows_group_by_series_and_keep_notes() {
        let (names, data, notes) = parse("f.csv", "series,x,y,note\na,1,2,h=8\nb,3,4\na,5,6,\n").unwrap();
        assert_eq!(names, ["a", "b"]);
        assert_eq!(data, [vec![(1.0, 2.0), (5.0, 6.0)], vec![(3.0, 4.0)]]);
        assert_eq!(notes, [(0, 0, "h=8".to_string())]);
    }

    #[test]
    fn bad_rows_name_the_file_and_line() {
        let e = parse("f.csv", "series,x,y\na,1,2\na,one,2\n").unwrap_err();
        assert!(e.starts_with("f.csv: line 3:"), "{e}");
        let e = parse("g.csv", "series,x,y\n").unwrap_err();
        assert!(e.contains("g.csv: no data rows"), "{e}");
    }
}
