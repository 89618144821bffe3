//! Parameter sweeps: grid axes from `--grid` arguments, the grid points in a fixed order,
//! sharding for cluster job arrays, and the `sweep.csv` table (one row per finished point).
//!
//! A grid argument is `KEY=START:STOP:STEP` or `KEY=V1,V2,...`; `KEY1,KEY2=...` links several case
//! keys to one axis (e.g. `mu_s,mu_r=0.3:0.8:0.1` sweeps μs = μr). Keys are the case file's dotted
//! keys (`friction.mu_s`); the short names `mu_s`, `mu_r`, `e`, `eta_r` are accepted as aliases.
use repose_vision::{ByMethod, Method};
use std::fmt::Write as _;

pub mod calibrate;

/// A sweep argument that cannot be understood; the message names the argument.
#[derive(thiserror::Error, Debug, PartialEq)]
#[error("--grid {arg}: {message}")]
pub struct GridError {
    /// The argument as given.
    pub arg: String,
    /// What is wrong and what was expected.
    pub message: String,
}

/// One axis of the grid: the case keys it sets and the values it takes.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Dotted case keys set to the axis value (several when linked).
    pub keys: Vec<String>,
    /// The values, in sweep order.
    pub values: Vec<f64>,
}

impl Axis {
    /// The axis label used in tables and file names (the keys' short names joined by `=`).
    pub fn label(&self) -> String {
        self.keys
            .iter()
            .map(|k| short_name(k))
            .collect::<Vec<_>>()
            .join("=")
    }
}

/// Expands the short aliases to the case file's dotted keys.
pub fn resolve_alias(key: &str) -> String {
    match key {
        "mu_s" | "mus" => "friction.mu_s".into(),
        "mu_r" | "mur" => "friction.mu_r".into(),
        "e" | "restitution" => "contact.restitution".into(),
        "eta_r" => "contact.eta_r".into(),
        other => other.into(),
    }
}

/// The last part of a dotted key (`friction.mu_s` → `mu_s`).
pub fn short_name(key: &str) -> &str {
    key.rsplit('.').next().unwrap_or(key)
}

/// Parses one `--grid` argument.
pub fn parse_axis(arg: &str) -> Result<Axis, GridError> {
    let err = |message: String| GridError {
        arg: arg.to_string(),
        message,
    };
    let (keys, spec) = arg.split_once('=').ok_or_else(|| {
        err("expected KEY=START:STOP:STEP or KEY=V1,V2,... (e.g. mu_s=0.1:1.0:0.1)".into())
    })?;
    let keys: Vec<String> = keys.split(',').map(|k| resolve_alias(k.trim())).collect();
    if keys
        .iter()
        .any(|k| k.is_empty() || k.split('.').any(str::is_empty))
    {
        return Err(err("empty key".into()));
    }
    let number = |s: &str| -> Result<f64, GridError> {
        let v: f64 = s
            .trim()
            .parse()
            .map_err(|_| err(format!("`{}` is not a number", s.trim())))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(err(format!("`{}` is not a finite number", s.trim())))
        }
    };
    let values = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        if parts.len() != 3 {
            return Err(err(format!(
                "`{spec}`: a range is START:STOP:STEP (three numbers)"
            )));
        }
        let (start, stop, step) = (number(parts[0])?, number(parts[1])?, number(parts[2])?);
        if step <= 0.0 {
            return Err(err(format!("step {step} must be > 0")));
        }
        if stop < start {
            return Err(err(format!("stop {stop} is below start {start}")));
        }
        let n = ((stop - start) / step + 1e-9).floor() as usize + 1;
        if n > 10_000 {
            return Err(err(format!(
                "{n} values: too many (at most 10000 per axis)"
            )));
        }
        // Values are computed from the index (no accumulated round-off) and rounded to 12 digits
        // so that 0.1:1.0:0.1 gives 0.3, not 0.30000000000000004.
        (0..n).map(|i| round12(start + i as f64 * step)).collect()
    } else {
        spec.split(',').map(number).collect::<Result<Vec<_>, _>>()?
    };
    if values.is_empty() {
        return Err(err("no values".into()));
    }
    Ok(Axis { keys, values })
}

fn round12(v: f64) -> f64 {
    let s = format!("{v:.12}");
    s.parse().unwrap_or(v)
}

/// One grid point: its index in the full grid and the value on each axis.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Position in the full grid (row-major over the axes, last axis fastest).
    pub index: usize,
    /// One value per axis.
    pub values: Vec<f64>,
}

impl Point {
    /// The `--set` overrides that realise this point on a case.
    pub fn overrides(&self, axes: &[Axis]) -> Vec<String> {
        let mut out = Vec::new();
        for (axis, v) in axes.iter().zip(&self.values) {
            for k in &axis.keys {
                out.push(format!("{k}={v}"));
            }
        }
        out
    }

    /// A folder name that sorts in grid order and says what the point is, e.g. `p0007_mu_s=0.6_mu_r=0.3`.
    pub fn dir_name(&self, axes: &[Axis]) -> String {
        let mut s = format!("p{:04}", self.index);
        for (axis, v) in axes.iter().zip(&self.values) {
            let _ = write!(s, "_{}={}", axis.label(), v);
        }
        s
    }
}

/// All points of the grid, last axis fastest.
pub fn points(axes: &[Axis]) -> Vec<Point> {
    let total: usize = axes.iter().map(|a| a.values.len()).product();
    (0..total)
        .map(|index| {
            let mut rem = index;
            let mut values = vec![0.0; axes.len()];
            for (k, axis) in axes.iter().enumerate().rev() {
                values[k] = axis.values[rem % axis.values.len()];
                rem /= axis.values.len();
            }
            Point { index, values }
        })
        .collect()
}

/// A shard `i/n` of a sweep: points whose index ≡ i (mod n); `i` counts from 0, as
/// `$SLURM_ARRAY_TASK_ID` with `--array=0-(n-1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0 ≤ i < n.
    pub i: usize,
    /// The number of shards.
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard {s}: expected I/N, e.g. 0/4"))?;
        let i: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s}: `{i}` is not a whole number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("--shard {s}: `{n}` is not a whole number"))?;
        if n == 0 || i >= n {
            return Err(format!(
                "--shard {s}: need 0 <= I < N (shards count from 0)"
            ));
        }
        Ok(Shard { i, n })
    }
}

impl Shard {
    /// Whether this shard runs the point.
    pub fn owns(&self, p: &Point) -> bool {
        p.index % self.n == self.i
    }
}

/// One row of `sweep.csv`: a finished grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Grid index.
    pub index: usize,
    /// Axis values.
    pub values: Vec<f64>,
    /// Each method's angle, mean and std over the views, degrees.
    pub angles: ByMethod<(f64, f64)>,
    /// Heap height, mm (mean over views).
    pub height_mm: f64,
    /// Grains left on the plate.
    pub particles_on_plate: u64,
    /// Wall time of the run, s.
    pub wall_s: f64,
    /// Silhouette RMSE and IoU against a reference photo set (`repose sweep --reference`).
    pub silhouette: Option<(f64, f64)>,
}

/// The columns after the methods', in order.
const AFTER_ANGLES: [&str; 3] = ["height_mm", "particles_on_plate", "wall_s"];

/// The columns after the axes, in order: per method its mean and std, then the heap's.
fn fixed_columns() -> Vec<String> {
    let mut c: Vec<String> = Method::ALL
        .iter()
        .flat_map(|m| [m.json_key().to_string(), format!("{}_std_deg", m.name())])
        .collect();
    c.extend(AFTER_ANGLES.map(String::from));
    c
}
/// The silhouette columns, written when a row has them.
const SILHOUETTE: [&str; 2] = ["silhouette_rmse", "silhouette_iou"];

/// The CSV header for the given axes (and the silhouette columns when `silhouette`).
pub fn csv_header(axes: &[Axis], silhouette: bool) -> Vec<String> {
    let mut h = vec!["index".to_string()];
    h.extend(axes.iter().map(Axis::label));
    h.extend(fixed_columns());
    if silhouette {
        h.extend(SILHOUETTE.iter().map(|s| s.to_string()));
    }
    h
}

/// Writes the table (rows sorted by index); the silhouette columns appear when any row has them
/// (empty for the others).
pub fn write_csv(axes: &[Axis], rows: &[Row]) -> String {
    let mut rows: Vec<&Row> = rows.iter().collect();
    rows.sort_by_key(|r| r.index);
    let silhouette = rows.iter().any(|r| r.silhouette.is_some());
    let mut w = csv::Writer::from_writer(Vec::new());
    let record = |w: &mut csv::Writer<Vec<u8>>, fields: Vec<String>| {
        w.write_record(&fields).expect("writing to memory");
    };
    record(&mut w, csv_header(axes, silhouette));
    for r in rows {
        let mut f = vec![r.index.to_string()];
        f.extend(r.values.iter().map(|v| v.to_string()));
        for (_, (mean, std)) in r.angles.iter() {
            f.extend([format!("{mean:.4}"), format!("{std:.4}")]);
        }
        f.extend([
            format!("{:.3}", r.height_mm),
            r.particles_on_plate.to_string(),
            format!("{:.1}", r.wall_s),
        ]);
        if silhouette {
            match r.silhouette {
                Some((rmse, iou)) => f.extend([format!("{rmse:.5}"), format!("{iou:.5}")]),
                None => f.extend([String::new(), String::new()]),
            }
        }
        record(&mut w, f);
    }
    String::from_utf8(w.into_inner().expect("writing to memory")).expect("CSV of UTF-8 text")
}

/// Reads a `sweep.csv` back: the axis labels and the rows. Errors name the line.
pub fn read_csv(text: &str) -> Result<(Vec<String>, Vec<Row>), String> {
    let mut r = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let header: Vec<String> = r
        .headers()
        .map_err(|e| format!("line 1: {e}"))?
        .iter()
        .map(String::from)
        .collect();
    if header.is_empty() || header.iter().all(String::is_empty) {
        return Err("empty file".into());
    }
    let bad_header =
        || "line 1: not a repose sweep.csv header (index,<axes...>,regression_deg,...)".to_string();
    let fixed = fixed_columns();
    let first_fixed = header
        .iter()
        .position(|h| *h == fixed[0])
        .ok_or_else(bad_header)?;
    let n_axes = first_fixed.saturating_sub(1);
    let tail: Vec<&str> = header[first_fixed..].iter().map(String::as_str).collect();
    let silhouette = tail.len() == fixed.len() + SILHOUETTE.len();
    if header[0] != "index"
        || n_axes == 0
        || tail[..fixed.len().min(tail.len())] != fixed[..]
        || !(tail.len() == fixed.len() || (silhouette && tail[fixed.len()..] == SILHOUETTE[..]))
    {
        return Err(bad_header());
    }
    let labels = header[1..first_fixed].to_vec();
    let mut rows = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            match e.kind() {
                csv::ErrorKind::UnequalLengths {
                    expected_len, len, ..
                } => format!("line {line}: {len} fields, expected {expected_len}"),
                _ => format!("line {line}: {e}"),
            }
        })?;
        let lno = rec.position().map_or(0, |p| p.line());
        let num = |i: usize| -> Result<f64, String> {
            match rec[i].parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!(
                    "line {lno}: `{}` (column {}) is not a finite number",
                    &rec[i], header[i]
                )),
            }
        };
        let values = (1..=n_axes).map(num).collect::<Result<Vec<_>, _>>()?;
        let b = first_fixed;
        let index: usize = rec[0]
            .parse()
            .map_err(|_| format!("line {lno}: bad index `{}`", &rec[0]))?;
        if rows.iter().any(|r: &Row| r.index == index) {
            return Err(format!("line {lno}: grid point {index} appears twice"));
        }
        let sil = b + fixed.len();
        let silhouette = if silhouette && !rec[sil].is_empty() {
            Some((num(sil)?, num(sil + 1)?))
        } else {
            None
        };
        let mut angles = ByMethod([(0.0, 0.0); Method::COUNT]);
        for (k, m) in Method::ALL.into_iter().enumerate() {
            angles[m] = (num(b + 2 * k)?, num(b + 2 * k + 1)?);
        }
        let h = b + 2 * Method::COUNT;
        rows.push(Row {
            index,
            values,
            angles,
            height_mm: num(h)?,
            particles_on_plate: num(h + 1)? as u64,
            wall_s: num(h + 2)?,
            silhouette,
        });
    }
    Ok((labels, rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_axis_has_exact_decimal_values() {
        let a = parse_axis("mu_s=0.1:1.0:0.1").unwrap();
        assert_eq!(a.keys, vec!["friction.mu_s"]);
        assert_eq!(a.values.len(), 10);
        assert_eq!(a.values[2], 0.3);
        assert_eq!(a.values[9], 1.0);
    }

    #[test]
    fn linked_and_list_axes() {
        let a = parse_axis("mu_s,mu_r=0.3,0.5").unwrap();
        assert_eq!(a.keys, vec!["friction.mu_s", "friction.mu_r"]);
        assert_eq!(a.values, vec![0.3, 0.5]);
        assert_eq!(a.label(), "mu_s=mu_r");
    }

    #[test]
    fn typos_are_clear_errors() {
        for bad in [
            "mu_s0.1:1.0:0.1",
            "mu_s=0.1:1.0",
            "mu_s=0.1:1.o:0.1",
            "mu_s=1:0.1:0.1",
            "mu_s=0:1:0",
            "=1,2",
        ] {
            let e = parse_axis(bad).unwrap_err();
            assert!(e.to_string().starts_with(&format!("--grid {bad}:")), "{e}");
        }
    }

    #[test]
    fn points_are_row_major_and_shards_partition_them() {
        let axes = vec![
            parse_axis("mu_s=0.1,0.2").unwrap(),
            parse_axis("mu_r=1,2,3").unwrap(),
        ];
        let p = points(&axes);
        assert_eq!(p.len(), 6);
        assert_eq!(p[1].values, vec![0.1, 2.0]);
        assert_eq!(p[3].values, vec![0.2, 1.0]);
        assert_eq!(
            p[3].overrides(&axes),
            vec!["friction.mu_s=0.2", "friction.mu_r=1"]
        );
        assert_eq!(p[3].dir_name(&axes), "p0003_mu_s=0.2_mu_r=1");
        let shards: Vec<Shard> = (0..4).map(|i| format!("{i}/4").parse().unwrap()).collect();
        for q in &p {
            assert_eq!(shards.iter().filter(|s| s.owns(q)).count(), 1);
        }
        assert!("4/4".parse::<Shard>().is_err());
        assert!("1-4".parse::<Shard>().is_err());
    }

    #[test]
    fn csv_round_trip() {
        let axes = vec![parse_axis("mu_s=0.1,0.2").unwrap()];
        let rows = vec![
            Row {
                index: 1,
                values: vec![0.2],
                angles: ByMethod::from_fn(|m| {
                    let k = m.index() as f64;
                    (35.5 - 5.25 * k, 0.5 + 0.25 * k)
                }),
                height_mm: 40.0,
                particles_on_plate: 9000,
                wall_s: 12.0,
                silhouette: Some((0.125, 0.75)),
            },
            Row {
                index: 0,
                values: vec![0.1],
                angles: ByMethod::from_fn(|m| {
                    let k = m.index() as f64;
                    (25.5 - 5.25 * k, 0.5 + 0.25 * k)
                }),
                height_mm: 30.0,
                particles_on_plate: 8000,
                wall_s: 11.0,
                silhouette: None,
            },
        ];
        let text = write_csv(&axes, &rows);
        let (labels, back) = read_csv(&text).unwrap();
        assert_eq!(labels, vec!["mu_s"]);
        assert_eq!(back.len(), 2);
        assert_eq!(back[0].index, 0);
        assert_eq!(back[1].angles[Method::Regression], (35.5, 0.5));
        assert_eq!(
            (back[0].silhouette, back[1].silhouette),
            (None, Some((0.125, 0.75)))
        );
        // without silhouettes the columns are left out
        let plain: Vec<Row> = back
            .iter()
            .cloned()
            .map(|r| Row {
                silhouette: None,
                ..r
            })
            .collect();
        let text2 = write_csv(&axes, &plain);
        assert!(
            !text2.contains("silhouette")
                && text
                    .lines()
                    .next()
                    .unwrap()
                    .ends_with(",silhouette_rmse,silhouette_iou")
        );
        assert_eq!(read_csv(&text2).unwrap().1, plain);
        assert!(read_csv("index,a\n").is_err());
        let nan = text.replace("35.5000", "NaN");
        assert!(read_csv(&nan)
            .unwrap_err()
            .starts_with("line 3: `NaN` (column regression_deg)"));
        let twice = format!("{text}{}", text.lines().nth(1).unwrap());
        assert!(read_csv(&twice)
            .unwrap_err()
            .contains("line 4: grid point 0 appears twice"));
    }
}
