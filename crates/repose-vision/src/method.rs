//! The measurement methods: the one set every table, plot, comparison, sweep column,
//! calibration and angle history loops over. Adding a method means adding a variant to
//! [`Method`] (and to [`Method::ALL`]) and its arm in [`Method::info`], which holds everything
//! that defines it: its value of a view, its names, its look in plots.
use crate::flank_uncertainty::HeapIntervals;
use crate::result::{HeapMeasurement, MeanStd, Summary, ViewMeasurement};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// One way of turning a measured view into an angle of repose, °.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Flank regression (SPEC §5): the mean of the two flank lines' angles.
    Regression,
    /// The equal-area isosceles triangle on the plate diameter.
    Triangle,
}

/// The methods that have fields of their own in repose's JSON and CSV contracts
/// (`schemas/*.schema.json`: `regression_deg`, `triangle_deg`, `regression_ci95_deg`, …). A
/// method added to [`Method`] is computed from the views everywhere but is not in those files
/// until their schemas get its fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stored {
    /// The `regression_*` fields.
    Regression,
    /// The `triangle_*` fields.
    Triangle,
}

impl Method {
    /// Every method, in table, column and plot order.
    pub const ALL: [Method; 2] = [Method::Regression, Method::Triangle];

    /// The number of methods.
    pub const COUNT: usize = Method::ALL.len();

    /// THE definition of each method: its value of a view, its names and its look. Adding a
    /// method is a variant of [`Method`] (and its place in [`Method::ALL`]) and its arm here.
    pub const fn info(self) -> &'static MethodInfo {
        match self {
            Method::Regression => &MethodInfo {
                of_view: |v| v.regression_deg.mean,
                stored: Some(Stored::Regression),
                name: "regression",
                json_key: "regression_deg",
                label: "regression",
                plot_label: "regression (flank mean)",
                description: "Flank regression (SPEC §5)",
                rgb: (31, 100, 200),
                marker: Marker::Circle,
            },
            Method::Triangle => &MethodInfo {
                of_view: |v| v.triangle_deg,
                stored: Some(Stored::Triangle),
                name: "triangle",
                json_key: "triangle_deg",
                label: "equal-area triangle",
                plot_label: "equal-area triangle",
                description: "Triangle (height and base)",
                rgb: (230, 120, 20),
                marker: Marker::Triangle,
            },
        }
    }

    /// The method's angle of one measured view, °.
    pub fn of_view(self, v: &ViewMeasurement) -> f64 {
        (self.info().of_view)(v)
    }

    /// The method's fields in the JSON and CSV contracts; None for a method they have none for.
    pub const fn stored(self) -> Option<Stored> {
        self.info().stored
    }

    /// The method's mean ± std over the views as the summary stores it; None for a method the
    /// summary (the JSON of `repose measure`) has no field for.
    pub fn of_summary(self, s: &Summary) -> Option<&MeanStd> {
        Some(match self.stored()? {
            Stored::Regression => &s.regression_deg,
            Stored::Triangle => &s.triangle_deg,
        })
    }

    /// The 95 % interval of the heap's mean angle by this method, when the measurement has one.
    pub fn ci95(self, i: &HeapIntervals) -> Option<[f64; 2]> {
        match self.stored()? {
            Stored::Regression => i.regression_ci95_deg,
            Stored::Triangle => i.triangle_ci95_deg,
        }
    }

    /// The short name: CLI option values, CSV column stems, file names ("regression").
    pub const fn name(self) -> &'static str {
        self.info().name
    }

    /// The key of the method's angle in the JSON outputs ("regression_deg").
    pub const fn json_key(self) -> &'static str {
        self.info().json_key
    }

    /// The human label in legends and captions ("equal-area triangle").
    pub fn label(self) -> &'static str {
        self.info().label
    }

    /// The label of the summary plot's legend, which says what the regression angle is.
    pub fn plot_label(self) -> &'static str {
        self.info().plot_label
    }

    /// What the method is, in a few words (e.g. the help of `--method`).
    pub fn description(self) -> &'static str {
        self.info().description
    }

    /// The method's colour (RGB) in every plot.
    pub const fn rgb(self) -> (u8, u8, u8) {
        self.info().rgb
    }

    /// The method's point marker in the per-view plots.
    pub const fn marker(self) -> Marker {
        self.info().marker
    }

    /// The position of the method in [`Method::ALL`].
    pub fn index(self) -> usize {
        Method::ALL
            .iter()
            .position(|&m| m == self)
            .expect("every method is in Method::ALL")
    }

    /// The names of every method, comma-separated (for messages).
    pub fn names() -> String {
        Method::ALL.map(Method::name).join(", ")
    }
}

/// What defines a method (see [`Method::info`]).
#[derive(Debug)]
pub struct MethodInfo {
    /// The method's angle of one measured view, °.
    pub of_view: fn(&ViewMeasurement) -> f64,
    /// Its fields in the JSON and CSV contracts (None: it has none).
    pub stored: Option<Stored>,
    /// The short name: CLI option values, CSV column stems, file names.
    pub name: &'static str,
    /// The key of its angle in the JSON outputs.
    pub json_key: &'static str,
    /// The human label in legends and captions.
    pub label: &'static str,
    /// The label of the summary plot's legend.
    pub plot_label: &'static str,
    /// What it is, in a few words (the help of `--method`).
    pub description: &'static str,
    /// Its colour (RGB) in every plot.
    pub rgb: (u8, u8, u8),
    /// Its point marker in the per-view plots.
    pub marker: Marker,
}

/// The shape of a method's per-view points in plots.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// A filled circle.
    Circle,
    /// A filled triangle.
    Triangle,
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is no method.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown method `{given}`: expected one of {}", Method::names())]
pub struct UnknownMethod {
    /// The name given.
    pub given: String,
}

impl FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Method, UnknownMethod> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMethod { given: s.into() })
    }
}

/// One value per method, indexed by [`Method`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ByMethod<T>(pub [T; Method::COUNT]);

impl<T> ByMethod<T> {
    /// The value of each method from `f`.
    pub fn from_fn(mut f: impl FnMut(Method) -> T) -> ByMethod<T> {
        ByMethod(Method::ALL.map(&mut f))
    }

    /// Each method with its value, in [`Method::ALL`] order.
    pub fn iter(&self) -> impl Iterator<Item = (Method, &T)> {
        Method::ALL.into_iter().zip(self.0.iter())
    }

    /// The values mapped by `f`.
    pub fn map<U>(&self, mut f: impl FnMut(Method, &T) -> U) -> ByMethod<U> {
        ByMethod::from_fn(|m| f(m, &self[m]))
    }
}

impl<T> std::ops::Index<Method> for ByMethod<T> {
    type Output = T;
    fn index(&self, m: Method) -> &T {
        &self.0[m.index()]
    }
}

impl<T> std::ops::IndexMut<Method> for ByMethod<T> {
    fn index_mut(&mut self, m: Method) -> &mut T {
        &mut self.0[m.index()]
    }
}

/// Serialised as a map from each method's [`Method::name`] to its value, in [`Method::ALL`]
/// order (flattened into a struct: one field per method, e.g. `"regression"`, `"triangle"`).
impl<T: Serialize> Serialize for ByMethod<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(Method::COUNT))?;
        for (m, v) in self.iter() {
            map.serialize_entry(m.name(), v)?;
        }
        map.end()
    }
}

/// Serialises a [`ByMethod`] as a map from each method's [`Method::json_key`] to its value
/// (`#[serde(flatten, serialize_with = "...")]`: fields `"regression_deg"`, `"triangle_deg"`).
pub fn serialize_by_json_key<T: Serialize, S: serde::Serializer>(
    b: &ByMethod<T>,
    s: S,
) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeMap;
    let mut map = s.serialize_map(Some(Method::COUNT))?;
    for (m, v) in b.iter() {
        map.serialize_entry(m.json_key(), v)?;
    }
    map.end()
}

/// Mean and sample standard deviation (n − 1; 0 for one value) of `v`.
pub fn mean_std(v: &[f64]) -> MeanStd {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let std = if v.len() > 1 {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    MeanStd { mean, std }
}

/// The method's mean ± std over `views`; None for no views. What [`crate::summarize`] stores.
pub fn stats_of_views(views: &[ViewMeasurement], m: Method) -> Option<MeanStd> {
    if views.is_empty() {
        return None;
    }
    let v: Vec<f64> = views.iter().map(|v| m.of_view(v)).collect();
    Some(mean_std(&v))
}

impl HeapMeasurement {
    /// The method's angle of each measured view, °, in view order.
    pub fn per_view(&self, m: Method) -> Vec<f64> {
        self.views.iter().map(|v| m.of_view(v)).collect()
    }

    /// The method's mean ± std over the measured views: the summary's (`regression_deg`, …),
    /// or for a method it has no field for (or without a summary) computed from the views as
    /// [`crate::summarize`] does; None when no view was measured.
    pub fn stats(&self, m: Method) -> Option<MeanStd> {
        match self.summary.as_ref().and_then(|s| m.of_summary(s)) {
            Some(a) => Some(a.clone()),
            None => stats_of_views(&self.views, m),
        }
    }

    /// Every method's mean ± std ([`HeapMeasurement::stats`]); None when a method has none (no
    /// view was measured).
    pub fn all_stats(&self) -> Option<ByMethod<MeanStd>> {
        let mut v = Vec::with_capacity(Method::COUNT);
        for m in Method::ALL {
            v.push(self.stats(m)?);
        }
        Some(ByMethod(v.try_into().ok()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_views::view;

    fn heap() -> HeapMeasurement {
        let views: Vec<_> = (0..5)
            .map(|k| view(k, 35.0 + 0.3 * k as f64, 32.0 - 0.7 * (k as f64).sin()))
            .collect();
        let summary = crate::summarize(&views);
        HeapMeasurement {
            views,
            failures: vec![],
            summary,
        }
    }

    #[test]
    fn names_round_trip_and_are_unique() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(m));
            assert_eq!(m.to_string(), m.name());
            assert_eq!(m.json_key(), format!("{}_deg", m.name()));
            assert_eq!(Method::ALL[m.index()], m);
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.name()));
        }
        let mut names: Vec<_> = Method::ALL.map(Method::name).to_vec();
        names.dedup();
        assert_eq!(names.len(), Method::COUNT);
        assert_eq!(Method::names(), "regression, triangle");
        let e = "both".parse::<Method>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown method `both`: expected one of regression, triangle"
        );
    }

    #[test]
    fn of_view_picks_the_methods_field() {
        let v = view(0, 36.5, 31.25);
        assert_eq!(Method::Regression.of_view(&v), 36.5);
        assert_eq!(Method::Triangle.of_view(&v), 31.25);
    }

    #[test]
    fn stats_equal_the_summary() {
        let h = heap();
        let s = h.summary.as_ref().unwrap();
        assert_eq!(h.stats(Method::Regression).unwrap(), s.regression_deg);
        assert_eq!(h.stats(Method::Triangle).unwrap(), s.triangle_deg);
        let all = h.all_stats().unwrap();
        assert_eq!(all[Method::Regression], s.regression_deg);
        assert_eq!(all[Method::Triangle], s.triangle_deg);
        assert_eq!(h.per_view(Method::Triangle)[2], h.views[2].triangle_deg);
        // without the summary, computed from the views: the same
        let bare = HeapMeasurement {
            summary: None,
            ..h.clone()
        };
        for m in Method::ALL {
            assert_eq!(bare.stats(m).as_ref(), m.of_summary(s));
        }
        // a stored summary is what the helpers give, whatever the views
        let mut stored = h.clone();
        stored.summary.as_mut().unwrap().triangle_deg.std = 0.5;
        assert_eq!(stored.stats(Method::Triangle).unwrap().std, 0.5);
        // a summary without views (as a hand-written measurement.json) still gives its values
        let no_views = HeapMeasurement {
            views: vec![],
            ..h.clone()
        };
        assert_eq!(
            no_views.all_stats().unwrap()[Method::Regression],
            s.regression_deg
        );
        // independent of summarize: the plain formula
        let reg: Vec<f64> = h.views.iter().map(|v| v.regression_deg.mean).collect();
        let mean = reg.iter().sum::<f64>() / 5.0;
        let sd = (reg.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 4.0).sqrt();
        assert!((s.regression_deg.mean - mean).abs() < 1e-12);
        assert!((s.regression_deg.std - sd).abs() < 1e-12);
        let empty = HeapMeasurement {
            views: vec![],
            failures: vec![],
            summary: None,
        };
        assert!(empty.stats(Method::Regression).is_none());
        assert!(empty.all_stats().is_none());
    }

    #[test]
    fn by_method_indexes_by_method() {
        let mut b = ByMethod::from_fn(|m| m.name().len());
        assert_eq!(b[Method::Regression], 10);
        b[Method::Triangle] = 1;
        let v: Vec<_> = b.iter().map(|(m, &n)| (m, n)).collect();
        assert_eq!(v, vec![(Method::Regression, 10), (Method::Triangle, 1)]);
        assert_eq!(b.map(|_, n| n * 2)[Method::Triangle], 2);
        assert_eq!(
            serde_json::to_string(&b).unwrap(),
            r#"{"regression":10,"triangle":1}"#
        );
        #[derive(Serialize)]
        struct Row {
            a: u8,
            #[serde(flatten, serialize_with = "serialize_by_json_key")]
            angles: ByMethod<usize>,
            z: u8,
        }
        let r = Row {
            a: 1,
            angles: b,
            z: 2,
        };
        assert_eq!(
            serde_json::to_string(&r).unwrap(),
            r#"{"a":1,"regression_deg":10,"triangle_deg":1,"z":2}"#
        );
    }
}
