//! Several atmospheres: the same scenario run with consecutive seeds, and every figure of
//! their summaries as a mean and a standard deviation (docs/simulation.md, "Several
//! seeds").
//!
//! The statistics are taken over the summaries as written (their JSON), leaf by leaf, so
//! that every figure a summary holds, now or later, gets its spread without a list to keep:
//! a number becomes its mean over the seeds (kept exactly when every seed gives the same
//! value, so that counts stay integers), and the sample standard deviation (`n - 1`) goes to
//! the same place of a second tree. Arrays of the same length and objects' common keys are
//! combined element by element; a value that is not a number is kept when every seed gives
//! it and is null otherwise. A figure that was not measured (NaN, written as null) in any
//! seed is null.

use super::summary::Summary;
use crate::sim::budget::{run_with_budget, ErrorBudget, Follow};
use crate::sim::run::{run_within, RunError};
use crate::sim::scenario::Scenario;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// The most seeds one run may ask for.
pub const MAX_SEEDS: u32 = 1000;

/// The spread of a run over several seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeedStatistics {
    /// The seeds, the first that of the run the summary describes.
    pub seeds: Vec<u64>,
    /// The summary with every number its mean over the seeds.
    pub mean: Value,
    /// The same tree with every number its sample standard deviation (0 for one seed).
    pub std: Value,
}

impl SeedStatistics {
    /// The statistics of `summaries`, the runs of `seeds` in order.
    pub fn of(seeds: Vec<u64>, summaries: &[Summary]) -> Self {
        let values: Vec<Value> =
            summaries.iter().map(|s| serde_json::to_value(s).unwrap_or(Value::Null)).map(without_seeds).collect();
        let refs: Vec<&Value> = values.iter().collect();
        let (mean, std) = combine(&refs);
        Self { seeds, mean, std }
    }
}

/// A summary's JSON without its own seed statistics (a first run's, when combined again).
fn without_seeds(mut value: Value) -> Value {
    if let Value::Object(map) = &mut value {
        map.remove("seeds");
    }
    value
}

/// The mean and the sample standard deviation of `values` (0 for fewer than two).
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// The mean and standard-deviation trees of equally shaped `values` (module docs).
fn combine(values: &[&Value]) -> (Value, Value) {
    let Some(first) = values.first() else {
        return (Value::Null, Value::Null);
    };
    match first {
        Value::Number(_) => {
            if values.iter().all(|v| v == first) {
                return ((*first).clone(), number(0.0));
            }
            match values.iter().map(|v| v.as_f64()).collect::<Option<Vec<f64>>>() {
                Some(numbers) => {
                    let (mean, std) = mean_std(&numbers);
                    (number(mean), number(std))
                }
                None => (Value::Null, Value::Null),
            }
        }
        Value::Array(items) => {
            let same = values.iter().all(|v| v.as_array().is_some_and(|a| a.len() == items.len()));
            if !same {
                return (Value::Null, Value::Null);
            }
            let (means, stds) = (0..items.len())
                .map(|i| {
                    let column: Vec<&Value> = values.iter().filter_map(|v| v.get(i)).collect();
                    combine(&column)
                })
                .unzip();
            (Value::Array(means), Value::Array(stds))
        }
        Value::Object(map) => {
            let mut means = serde_json::Map::new();
            let mut stds = serde_json::Map::new();
            for key in map.keys() {
                let column: Vec<&Value> = values.iter().filter_map(|v| v.get(key)).collect();
                if column.len() != values.len() {
                    continue;
                }
                let (m, s) = combine(&column);
                means.insert(key.clone(), m);
                if !s.is_null() {
                    stds.insert(key.clone(), s);
                }
            }
            (Value::Object(means), Value::Object(stds))
        }
        other => {
            let kept = if values.iter().all(|v| v == other) { (*other).clone() } else { Value::Null };
            (kept, Value::Null)
        }
    }
}

/// A finite number as JSON (null otherwise, as the summaries write NaN).
fn number(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// The `count` seeds from `first` on, or `None` when they pass 2^63 - 1 (the range a
/// scenario file holds).
pub fn seed_list(first: u64, count: u32) -> Option<Vec<u64>> {
    let last = first.checked_add(u64::from(count.max(1)) - 1).filter(|&l| l <= i64::MAX as u64)?;
    Some((first..=last).collect())
}

/// Every seed's summary, `first` (the run of `seeds[0]`) first: `scenario` run again with
/// each of the other `seeds` (the summaries named `name`), quietly, with the error budget
/// when `budget`; or `None` when `stop` ended a run early.
///
/// # Errors
///
/// The first failed run's [`RunError`].
pub fn run_seeds(
    scenario: &Scenario,
    name: &str,
    first: &Summary,
    seeds: &[u64],
    max_bytes: Option<u64>,
    budget: bool,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Option<Vec<Summary>>, RunError> {
    let mut summaries = Vec::with_capacity(seeds.len());
    summaries.push(first.clone());
    for &seed in seeds.iter().skip(1) {
        let mut s = scenario.clone();
        s.simulation.seed = seed;
        let (result, error_budget): (_, Option<ErrorBudget>) = if budget {
            run_with_budget(&s, &mut Follow(stop), max_bytes, stop)?
        } else {
            (run_within(&s, &mut Follow(stop), max_bytes)?, None)
        };
        if result.steps_done < s.simulation.steps || (budget && error_budget.is_none()) {
            return Ok(None);
        }
        let mut summary = Summary::of_run(name.to_string(), &s, &result, None).map_err(RunError::Core)?;
        summary.budget = error_budget;
        summaries.push(summary);
    }
    Ok(Some(summaries))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn numbers_get_mean_and_spread_and_the_rest_is_kept_when_equal() {
        let a = json!({"n": 3, "x": 1.0, "s": "a", "v": [1.0, 2.0], "t": "p", "only_a": 1});
        let b = json!({"n": 3, "x": 3.0, "s": "a", "v": [3.0, 2.0], "t": "q"});
        let (mean, std) = combine(&[&a, &b]);
        assert_eq!(mean, json!({"n": 3, "x": 2.0, "s": "a", "v": [2.0, 2.0], "t": null}));
        assert_eq!(std, json!({"n": 0.0, "x": std::f64::consts::SQRT_2, "v": [std::f64::consts::SQRT_2, 0.0]}));
        // Arrays of different lengths, and a number against a null, are not combined.
        let (m, s) = combine(&[&json!([1.0]), &json!([1.0, 2.0])]);
        assert!(m.is_null() && s.is_null());
        let (m, s) = combine(&[&json!(1.0), &json!(null)]);
        assert!(m.is_null() && s.is_null());
    }

    #[test]
    fn mean_and_sample_deviation() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        approx::assert_relative_eq!(s, (5.0f64 / 3.0).sqrt(), max_relative = 1e-15);
        assert_eq!(mean_std(&[7.0]), (7.0, 0.0));
        assert!(mean_std(&[]).0.is_nan());
    }

    #[test]
    fn seeds_stay_within_the_range_a_file_holds() {
        assert_eq!(seed_list(5, 3), Some(vec![5, 6, 7]));
        assert_eq!(seed_list(5, 1), Some(vec![5]));
        assert_eq!(seed_list(i64::MAX as u64, 1), Some(vec![i64::MAX as u64]));
        assert_eq!(seed_list(i64::MAX as u64, 2), None);
        assert_eq!(seed_list(u64::MAX, 2), None);
    }
}
