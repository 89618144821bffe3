//! Comparing two heaps (lab photos, simulated runs, …) measured by the same pipeline: per
//! method, the per-view values' mean ± std and n on each side, the difference B − A with its
//! Welch 95 % confidence interval, and whether they agree (0 inside the interval); plus the
//! whole-silhouette map comparison when both sides have images.
use crate::method::Method;
use crate::result::HeapMeasurement;
use crate::silhouette_map::MapComparison;
use crate::stats::{welch, Sample, Welch};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One method (or quantity) compared.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MethodComparison {
    /// "regression_deg", "triangle_deg" or "height_mm"
    pub method: String,
    /// None when that side has no measured view
    pub a: Option<Sample>,
    /// the same for B
    pub b: Option<Sample>,
    /// None when a side has no measured view
    pub test: Option<Welch>,
}

/// The whole comparison: what `repose compare --json` prints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HeapComparison {
    /// side A as given (its path)
    pub a: String,
    /// side B as given (its path)
    pub b: String,
    /// one entry per compared row, in the order of [`Compared::all`] (the methods, then the height)
    pub methods: Vec<MethodComparison>,
    /// whole-silhouette comparison (None when a side has no images)
    pub map: Option<MapComparison>,
    /// where the map picture was written
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map_image: Option<String>,
    /// how each side was obtained and which of its views were not measured
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// What is compared: a method's angle, or a quantity that is not a method.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Compared {
    /// A method's angle, °.
    Angle(Method),
    /// The heap height, mm.
    HeightMm,
}

impl Compared {
    /// Every row of the table, in order: the methods, then the height.
    pub fn all() -> Vec<Compared> {
        let mut v: Vec<Compared> = Method::ALL.into_iter().map(Compared::Angle).collect();
        v.push(Compared::HeightMm);
        v
    }

    /// The row's name in the table and the JSON ("regression_deg", …, "height_mm").
    pub fn key(self) -> &'static str {
        match self {
            Compared::Angle(m) => m.json_key(),
            Compared::HeightMm => "height_mm",
        }
    }

    /// The per-view values.
    pub fn per_view(self, m: &HeapMeasurement) -> Vec<f64> {
        match self {
            Compared::Angle(k) => m.per_view(k),
            Compared::HeightMm => m.views.iter().map(|v| v.height_mm).collect(),
        }
    }
}

/// Compares each method of B against A at confidence `level` (e.g. 0.95).
pub fn compare_measurements(
    a: &HeapMeasurement,
    b: &HeapMeasurement,
    level: f64,
) -> Vec<MethodComparison> {
    Compared::all()
        .into_iter()
        .map(|row| {
            let (sa, sb) = (Sample::of(&row.per_view(a)), Sample::of(&row.per_view(b)));
            let test = match (&sa, &sb) {
                (Some(x), Some(y)) => Some(welch(x, y, level)),
                _ => None,
            };
            MethodComparison {
                method: row.key().to_string(),
                a: sa,
                b: sb,
                test,
            }
        })
        .collect()
}

fn fmt_sample(s: &Option<Sample>) -> String {
    match s {
        Some(s) => format!("{:.2} ± {:.2} (n {})", s.mean, s.std, s.n),
        None => "no views".into(),
    }
}

/// The human-readable table of a comparison.
pub fn format_table(c: &HeapComparison) -> String {
    let mut out = format!("A: {}\nB: {}\n\n", c.a, c.b);
    let head = [
        "method",
        "A mean ± std (n)",
        "B mean ± std (n)",
        "B − A",
        "95 % CI (Welch)",
        "agree",
    ];
    let mut rows: Vec<[String; 6]> = vec![head.map(String::from)];
    for m in &c.methods {
        let (diff, ci, agree) = match &m.test {
            Some(t) => (
                format!("{:+.2}", t.difference),
                t.ci.map(|[l, h]| format!("[{l:+.2}, {h:+.2}]"))
                    .unwrap_or_else(|| "cannot test".into()),
                match t.agree {
                    Some(true) => "yes".into(),
                    Some(false) => "NO".into(),
                    None => "-".into(),
                },
            ),
            None => ("-".into(), "-".into(), "-".into()),
        };
        rows.push([
            m.method.clone(),
            fmt_sample(&m.a),
            fmt_sample(&m.b),
            diff,
            ci,
            agree,
        ]);
    }
    let widths: Vec<usize> = (0..6)
        .map(|k| rows.iter().map(|r| r[k].chars().count()).max().unwrap_or(0))
        .collect();
    for r in &rows {
        let cells: Vec<String> = r
            .iter()
            .zip(&widths)
            .map(|(s, w)| format!("{s}{}", " ".repeat(w - s.chars().count())))
            .collect();
        out.push_str(cells.join("  ").trim_end());
        out.push('\n');
    }
    for m in &c.methods {
        if let Some(note) = m.test.as_ref().and_then(|t| t.note.as_ref()) {
            out.push_str(&format!("note ({}): {note}\n", m.method));
        }
    }
    match &c.map {
        Some(map) => out.push_str(&format!(
            "\nsilhouette map ({} × {} cells of {} mm): RMSE {:.4}, IoU {:.4}\n",
            map.cols, map.rows, map.cell_mm, map.rmse, map.iou
        )),
        None => out.push_str("\nsilhouette map: not compared (a side has no images)\n"),
    }
    if let Some(p) = &c.map_image {
        out.push_str(&format!("map picture: {p}\n"));
    }
    for n in &c.notes {
        out.push_str(&format!("note: {n}\n"));
    }
    out
}
