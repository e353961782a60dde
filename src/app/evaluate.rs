//! `mapmerge eval`: the merge on cases with a known answer, per map and per family.

use crate::eval::{self, EvalError, FamilySummary, MapResult};
use crate::merge::MergeOptions;
use std::path::PathBuf;

/// What `mapmerge eval` is asked to do.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// Case folders, or folders with case folders anywhere below them.
    pub cases: Vec<PathBuf>,
    /// The merge's options.
    pub merge: MergeOptions,
}

/// What `mapmerge eval` found.
#[derive(Debug, Clone)]
pub struct EvalReport {
    /// One result per map of every case, in case order.
    pub results: Vec<MapResult>,
    /// Per family: the confusion table and the median time.
    pub families: Vec<FamilySummary>,
}

/// Runs `mapmerge eval`: finds every case below `options.cases`, merges each and judges every
/// map against its truth; `on_map` sees each result as soon as its case is done.
pub fn eval(
    options: &EvalOptions,
    on_map: &mut dyn FnMut(&MapResult),
) -> Result<EvalReport, EvalError> {
    let mut found = Vec::new();
    for path in &options.cases {
        found.extend(eval::find_cases(path)?);
    }
    let mut results = Vec::new();
    for (dir, name) in &found {
        let case = eval::load_case(dir, name)?;
        let rows = eval::evaluate(&case, &options.merge)?;
        rows.iter().for_each(&mut *on_map);
        results.extend(rows);
    }
    let families = eval::summarise(&results);
    Ok(EvalReport { results, families })
}

/// One map's result as a line of text: case, map, right or wrong, accepted or declined, the
/// error, the confidence, the time and the reason.
pub fn result_line(r: &MapResult) -> String {
    let error = match (r.error_m, r.error_deg) {
        (Some(d), Some(a)) => format!("{d:.2} m {a:.1}°"),
        _ => "no truth".to_string(),
    };
    format!(
        "{}#{} {} {} ({error}) confidence {:.2}, {:.2} s: {}",
        r.case,
        r.map,
        if r.right { "right" } else { "wrong" },
        if r.accepted { "accepted" } else { "declined" },
        r.confidence,
        r.seconds,
        r.reason
    )
}

impl EvalReport {
    /// The `--json` object: every map's result and the per-family tables.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({"results": self.results, "families": self.families})
    }

    /// The per-family tables as Markdown.
    pub fn markdown(&self) -> String {
        eval::markdown(&self.families)
    }
}
