//! `drape bench --suite`: speed against accuracy, one family of methods at a time. Every
//! setting of a method is a point (median time, error against the family's stated
//! reference); each family gets a chart of error against time (log axes, the Pareto front
//! drawn, the peer's point where a peer does the same job), `results.csv` holds every
//! point, and a table is printed. `--quick` runs smaller problems and fewer settings.

mod frames;
mod perturbation;
mod rendering;
mod scaling;
mod shape;
mod terrain;

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::{Error, Result};

/// What to run and where the results go.
#[derive(Clone, Debug)]
pub struct SuiteOptions {
    /// Smaller problems and fewer settings (minutes, not tens of minutes).
    pub quick: bool,
    /// Directory for `results.csv` and the charts.
    pub out: PathBuf,
    /// Only these families (perturbation, rendering, terrain, frames, shape, scaling); all
    /// when empty.
    pub only: Vec<String>,
}

/// What runs a family (or a set of them): `quick` in, the families out.
type FamilyRun = dyn Fn(bool) -> Result<Vec<Family>>;

/// The families, in the order they run.
pub const FAMILIES: [&str; 6] = ["perturbation", "rendering", "terrain", "frames", "shape", "scaling"];

/// One measured setting of one method.
#[derive(Clone, Debug)]
pub struct Point {
    /// The method (a series on the chart).
    pub method: String,
    /// The setting, in words.
    pub setting: String,
    /// The family's error measure, or for a scaling family its time or memory (what
    /// and its unit: [`Family::error_label`]).
    pub y: f64,
    /// Median wall time, seconds, or for a scaling family the problem's size
    /// ([`Family::time_label`]).
    pub x: f64,
    /// True for a peer's point (another tool doing the same job).
    pub peer: bool,
}

/// One family of methods measured against one reference.
#[derive(Clone, Debug)]
pub struct Family {
    /// Short name (file names, the CSV).
    pub name: &'static str,
    /// Chart title.
    pub title: String,
    /// What the error is, with its unit.
    pub error_label: String,
    /// What the time is.
    pub time_label: String,
    /// What every error is measured against.
    pub reference: String,
    /// The points.
    pub points: Vec<Point>,
    /// Facts worth printing beside the table (fits, peers missing and why).
    pub notes: Vec<String>,
    /// Draw the Pareto front (off for scaling charts, whose x is not a cost).
    pub pareto: bool,
}

/// Median of `runs` timings of `f` (seconds), after one untimed warm-up run when
/// `warm_up`; returns the last result too.
pub fn median_time<T>(runs: usize, warm_up: bool, mut f: impl FnMut() -> T) -> (f64, T) {
    if warm_up {
        drop(f());
    }
    let mut times = Vec::new();
    let mut last = None;
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        let r = f();
        times.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    (crate::bench::median(times), last.expect("at least one run"))
}

/// The `q` quantile (0..1) of `v` (sorted here; NaN last); NaN when empty.
pub fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The points no other point beats on both time and error (ascending time).
pub fn pareto_front(points: &[Point]) -> Vec<&Point> {
    let mut v: Vec<&Point> = points.iter().filter(|p| p.y.is_finite() && p.x.is_finite()).collect();
    v.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let mut front: Vec<&Point> = Vec::new();
    for p in v {
        if front.last().is_none_or(|l| p.y < l.y) {
            front.push(p);
        }
    }
    front
}

/// Runs every family, writes `results.csv` and the charts into `opts.out`, and returns
/// the families (for the table).
pub fn run(opts: &SuiteOptions) -> Result<Vec<Family>> {
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| Error::msg(format!("{}: cannot create the directory: {e}", opts.out.display())))?;
    let q = opts.quick;
    let mut families = Vec::new();
    let one = |f: fn(bool) -> Result<Family>| move |q| f(q).map(|f| vec![f]);
    let runs: [(&str, Box<FamilyRun>); 6] = [
        ("perturbation", Box::new(one(perturbation::run))),
        ("rendering", Box::new(one(rendering::run))),
        ("terrain", Box::new(one(terrain::run))),
        ("frames", Box::new(one(frames::run))),
        ("shape", Box::new(one(shape::run))),
        ("scaling", Box::new(scaling::run)),
    ];
    if let Some(bad) = opts.only.iter().find(|f| !FAMILIES.contains(&f.as_str())) {
        return Err(Error::Usage(format!(
            "--family {bad}: no such family (there are {})",
            FAMILIES.join(", ")
        )));
    }
    if !cfg!(feature = "charts") {
        eprintln!("suite: no charts (this drape was built without the charts feature; cargo build --release --features charts draws them): results.csv and the table only");
    }
    for (name, run) in runs {
        if !opts.only.is_empty() && !opts.only.iter().any(|f| f == name) {
            continue;
        }
        let t = Instant::now();
        eprintln!("suite: {name} ...");
        for f in run(q)? {
            eprintln!(
                "suite: {}: {} points ({:.1} s so far)",
                f.name,
                f.points.len(),
                t.elapsed().as_secs_f64()
            );
            chart(&opts.out, &f)?;
            families.push(f);
        }
    }
    write_csv(&opts.out.join("results.csv"), &families)?;
    Ok(families)
}

/// `DIR/<family>.png` and `.svg` (a build without the `charts` feature writes only the
/// CSV and the table).
#[cfg(not(feature = "charts"))]
fn chart(_dir: &Path, _f: &Family) -> Result<()> {
    Ok(())
}

/// `DIR/<family>.png` and `.svg`.
#[cfg(feature = "charts")]
fn chart(dir: &Path, f: &Family) -> Result<()> {
    use crate::chart::{pareto_chart, Series};
    let mut methods: Vec<&str> = Vec::new();
    for p in &f.points {
        if !methods.contains(&p.method.as_str()) {
            methods.push(&p.method);
        }
    }
    let series: Vec<(Series, bool)> = methods
        .iter()
        .map(|m| {
            let pts: Vec<&Point> = f.points.iter().filter(|p| p.method == *m).collect();
            (
                Series {
                    name: m.to_string(),
                    points: pts.iter().map(|p| (p.x, p.y)).collect(),
                },
                pts.iter().any(|p| p.peer),
            )
        })
        .collect();
    let front: Vec<(f64, f64)> = if f.pareto {
        pareto_front(&f.points).iter().map(|p| (p.x, p.y)).collect()
    } else {
        Vec::new()
    };
    for ext in ["png", "svg"] {
        pareto_chart(
            &dir.join(format!("{}.{ext}", f.name)),
            (900, 560),
            &f.title,
            &f.time_label,
            &f.error_label,
            &series,
            &front,
        )?;
    }
    Ok(())
}

fn write_csv(path: &Path, families: &[Family]) -> Result<()> {
    let mut s = String::from("family,method,setting,y,y_measure,x,x_measure,peer\n");
    let q = |t: &str| format!("\"{}\"", t.replace('"', "'"));
    for f in families {
        for p in &f.points {
            s.push_str(&format!(
                "{},{},{},{:e},{},{:e},{},{}\n",
                f.name,
                q(&p.method),
                q(&p.setting),
                p.y,
                q(&f.error_label),
                p.x,
                q(&f.time_label),
                p.peer
            ));
        }
    }
    crate::output::write_atomic(path, |tmp| {
        std::fs::write(tmp, s.as_bytes()).map_err(|e| Error::io(tmp, e))
    })
}

/// The repository folder (the current one, else the one drape was built from) whose
/// `files` all exist: where a peer's venv and scripts are.
pub fn repository_with(files: &[&str]) -> Option<PathBuf> {
    [PathBuf::from("."), PathBuf::from(env!("CARGO_MANIFEST_DIR"))]
        .into_iter()
        .find(|r| files.iter().all(|f| r.join(f).exists()))
}

/// The printed table: per family its reference, every point, the Pareto front marked.
pub fn table(families: &[Family]) -> Vec<String> {
    let mut out = Vec::new();
    for f in families {
        out.push(format!("## {} ({})", f.name, f.title));
        out.push(format!("reference: {}", f.reference));
        out.push(format!(
            "{:<40} {:<26} {:>11} {:>11}  front",
            "method", "setting", "y", "x"
        ));
        let front = pareto_front(&f.points);
        for p in &f.points {
            let on = f.pareto && front.iter().any(|q| std::ptr::eq(*q, p));
            out.push(format!(
                "{:<40} {:<26} {:>11.3e} {:>11.3e}  {}{}",
                p.method,
                p.setting,
                p.y,
                p.x,
                if on { "*" } else { "" },
                if p.peer { " (peer)" } else { "" }
            ));
        }
        out.push(format!("y: {}; x: {}", f.error_label, f.time_label));
        out.extend(f.notes.iter().map(|n| format!("note: {n}")));
        out.push(String::new());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64) -> Point {
        Point {
            method: "m".into(),
            setting: format!("{x}"),
            y,
            x,
            peer: false,
        }
    }

    #[test]
    fn the_pareto_front_keeps_what_nothing_beats() {
        let pts = [
            p(1.0, 5.0),
            p(2.0, 3.0),
            p(3.0, 4.0),
            p(4.0, 1.0),
            p(0.5, 9.0),
            p(5.0, f64::NAN),
        ];
        let front: Vec<f64> = pareto_front(&pts).iter().map(|p| p.x).collect();
        assert_eq!(front, vec![0.5, 1.0, 2.0, 4.0]);
        assert!(pareto_front(&[]).is_empty());
    }

    #[test]
    fn quantiles_and_medians() {
        let mut v = vec![3.0, 1.0, 2.0, 5.0, 4.0];
        assert_eq!(quantile(&mut v, 0.5), 3.0);
        assert_eq!(quantile(&mut v, 1.0), 5.0);
        assert!(quantile(&mut [], 0.5).is_nan());
        let (t, r) = median_time(3, true, || 7);
        assert!(t >= 0.0 && r == 7);
    }
}
