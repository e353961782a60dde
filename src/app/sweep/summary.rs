//! A sweep's rows (one per merged map) and their summary: success and wrong-accept rates with
//! Wilson 95 % intervals, overall and by style, overlap bin and robot count; the CSV, the
//! Markdown table and the plot of success against overlap.

use crate::geometry::Pose2;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// A map is placed right within this distance of the truth where its known centre lands,
/// metres (five cells of the sweep's 0.05 m maps) …
pub const RIGHT_METRES: f64 = 0.25;
/// … and within this rotation, degrees.
pub const RIGHT_DEGREES: f64 = 2.0;

/// One map of one run (every map but map 0, the reference frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapRow {
    /// The run's id (its folder under `runs/`).
    pub run: String,
    /// The arena's style.
    pub style: String,
    /// The arena's seed.
    pub arena_seed: u64,
    /// Robots in the run.
    pub robots: usize,
    /// The run's assignment spread (see `RunPlan::spread`).
    pub spread: f64,
    /// The map's index (robot `k`'s map; map 0 is the reference).
    pub map: usize,
    /// Fraction of this map's known cells that another robot's map also knows (true poses):
    /// what the merge has to go on.
    pub overlap: f64,
    /// The pose found, in map 0's frame.
    pub found: Pose2,
    /// The true pose, in map 0's frame.
    pub truth: Pose2,
    /// Error where the map's known centre lands, metres.
    pub error_m: f64,
    /// Rotation error, degrees.
    pub error_deg: f64,
    /// Whether the found pose is right ([`RIGHT_METRES`], [`RIGHT_DEGREES`]).
    pub right: bool,
    /// Whether the merge accepted the map.
    pub accepted: bool,
    /// The merge's confidence.
    pub confidence: f64,
    /// The merge's reason.
    pub reason: String,
    /// The features of the match that decided ([`crate::merge::evidence::FEATURES`]), when a
    /// match did.
    pub features: Option<[f64; 6]>,
    /// Simulation seconds of the run (wall time).
    pub simulate_s: f64,
    /// Merge seconds of the run (wall time).
    pub merge_s: f64,
}

impl MapRow {
    /// Accepted at the right pose.
    pub fn success(&self) -> bool {
        self.accepted && self.right
    }
    /// Accepted at a wrong pose.
    pub fn wrong_accept(&self) -> bool {
        self.accepted && !self.right
    }
}

/// The CSV columns, in order, and how each is written.
type Column = (&'static str, fn(&MapRow) -> String);

const COLUMNS: &[Column] = &[
    ("run", |r| r.run.clone()),
    ("style", |r| r.style.clone()),
    ("arena_seed", |r| r.arena_seed.to_string()),
    ("robots", |r| r.robots.to_string()),
    ("spread", |r| format!("{:.2}", r.spread)),
    ("map", |r| r.map.to_string()),
    ("overlap", |r| format!("{:.4}", r.overlap)),
    ("found_x_m", |r| format!("{:.4}", r.found.x)),
    ("found_y_m", |r| format!("{:.4}", r.found.y)),
    ("found_theta_deg", |r| {
        format!("{:.3}", r.found.theta.to_degrees())
    }),
    ("true_x_m", |r| format!("{:.4}", r.truth.x)),
    ("true_y_m", |r| format!("{:.4}", r.truth.y)),
    ("true_theta_deg", |r| {
        format!("{:.3}", r.truth.theta.to_degrees())
    }),
    ("error_m", |r| format!("{:.4}", r.error_m)),
    ("error_deg", |r| format!("{:.3}", r.error_deg)),
    ("right", |r| r.right.to_string()),
    ("accepted", |r| r.accepted.to_string()),
    ("confidence", |r| format!("{:.4}", r.confidence)),
    ("omega", |r| feature(r, 0)),
    ("omega_gap", |r| feature(r, 1)),
    ("kappa_gap", |r| feature(r, 2)),
    ("worst_tile_omega", |r| feature(r, 3)),
    ("discordant_share", |r| feature(r, 4)),
    ("runner_up_margin", |r| feature(r, 5)),
    ("simulate_s", |r| format!("{:.3}", r.simulate_s)),
    ("merge_s", |r| format!("{:.3}", r.merge_s)),
];

/// Feature `k` of a row to four places, or empty.
fn feature(r: &MapRow, k: usize) -> String {
    r.features.map_or(String::new(), |f| format!("{:.4}", f[k]))
}

/// The rows as CSV, one line per map, with a header.
pub fn csv(rows: &[MapRow]) -> String {
    let mut s = COLUMNS.iter().map(|c| c.0).collect::<Vec<_>>().join(",");
    s.push('\n');
    for r in rows {
        let fields: Vec<String> = COLUMNS.iter().map(|c| (c.1)(r)).collect();
        s.push_str(&fields.join(","));
        s.push('\n');
    }
    s
}

/// A proportion with its Wilson score interval (95 %).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    /// Successes.
    pub count: usize,
    /// Trials.
    pub of: usize,
    /// `count / of` (0 without trials).
    pub rate: f64,
    /// Lower end of the 95 % interval.
    pub low: f64,
    /// Upper end of the 95 % interval.
    pub high: f64,
}

/// The normal quantile of a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

impl Rate {
    /// `count` of `of` with its Wilson score interval (Wilson 1927): centre
    /// `(p + z²/2n) / (1 + z²/n)`, half-width `z √(p(1−p)/n + z²/4n²) / (1 + z²/n)`; without
    /// trials the interval is [0, 1].
    pub fn wilson(count: usize, of: usize) -> Rate {
        if of == 0 {
            return Rate {
                count,
                of,
                rate: 0.0,
                low: 0.0,
                high: 1.0,
            };
        }
        let n = of as f64;
        let p = count as f64 / n;
        let z2 = Z95 * Z95;
        let denominator = 1.0 + z2 / n;
        let centre = (p + z2 / (2.0 * n)) / denominator;
        let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
        Rate {
            count,
            of,
            rate: p,
            low: (centre - half).max(0.0),
            high: (centre + half).min(1.0),
        }
    }

    /// `12/40 = 30.0 % [17.9, 45.8]`.
    pub fn describe(&self) -> String {
        format!(
            "{}/{} = {:.1} % [{:.1}, {:.1}]",
            self.count,
            self.of,
            100.0 * self.rate,
            100.0 * self.low,
            100.0 * self.high
        )
    }
}

/// One group of maps (all, a style, an overlap bin, a robot count) and its rates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// What the group is, e.g. `style red` or `overlap 0.25–0.50`.
    pub name: String,
    /// Maps accepted at the right pose, of all maps of the group.
    pub success: Rate,
    /// Maps accepted at a wrong pose, of all maps of the group.
    pub wrong_accept: Rate,
    /// Maps declined, of all maps of the group.
    pub declined: Rate,
    /// Maps whose found pose is right (accepted or not), of all maps of the group.
    pub right_pose: Rate,
}

fn group(name: String, rows: &[&MapRow]) -> Group {
    let n = rows.len();
    let count = |f: &dyn Fn(&MapRow) -> bool| rows.iter().filter(|r| f(r)).count();
    Group {
        name,
        success: Rate::wilson(count(&MapRow::success), n),
        wrong_accept: Rate::wilson(count(&MapRow::wrong_accept), n),
        declined: Rate::wilson(count(&|r| !r.accepted), n),
        right_pose: Rate::wilson(count(&|r| r.right), n),
    }
}

/// The overlap bins' lower edges; the last bin ends at 1.
pub const OVERLAP_BINS: &[f64] = &[0.0, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8];

/// The bin of an overlap fraction.
fn overlap_bin(overlap: f64) -> usize {
    OVERLAP_BINS
        .iter()
        .rposition(|&lo| overlap >= lo)
        .unwrap_or(0)
}

fn bin_edges(b: usize) -> (f64, f64) {
    (
        OVERLAP_BINS[b],
        OVERLAP_BINS.get(b + 1).copied().unwrap_or(1.0),
    )
}

/// A sweep's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Runs that produced rows.
    pub runs: usize,
    /// Runs that failed (listed in `failures`).
    pub failed_runs: usize,
    /// Every map.
    pub all: Group,
    /// By style.
    pub by_style: Vec<Group>,
    /// By overlap bin ([`OVERLAP_BINS`]).
    pub by_overlap: Vec<Group>,
    /// By style and overlap bin.
    pub by_style_and_overlap: Vec<Group>,
    /// By robot count.
    pub by_robots: Vec<Group>,
    /// Median simulation and merge seconds per run.
    pub median_simulate_s: f64,
    /// …
    pub median_merge_s: f64,
    /// Maps accepted at a wrong pose or right but declined, with their runs (to replay).
    pub misses: Vec<String>,
    /// Runs that failed, with why.
    pub failures: Vec<String>,
}

fn styles_of(rows: &[MapRow]) -> Vec<String> {
    let mut styles: Vec<String> = Vec::new();
    for r in rows {
        if !styles.contains(&r.style) {
            styles.push(r.style.clone());
        }
    }
    styles
}

/// Summarises `rows` (of `runs` runs; `failures` the runs that produced none, with why).
pub fn summarise(rows: &[MapRow], runs: usize, failures: Vec<String>) -> Summary {
    let all: Vec<&MapRow> = rows.iter().collect();
    let styles = styles_of(rows);
    let by_style = styles
        .iter()
        .map(|s| group(format!("style {s}"), &filter(&all, |r| &r.style == s)))
        .collect();
    let bins: Vec<usize> = (0..OVERLAP_BINS.len())
        .filter(|&b| rows.iter().any(|r| overlap_bin(r.overlap) == b))
        .collect();
    let bin_name = |b: usize| {
        let (lo, hi) = bin_edges(b);
        format!("overlap {lo:.2}–{hi:.2}")
    };
    let by_overlap = bins
        .iter()
        .map(|&b| group(bin_name(b), &filter(&all, |r| overlap_bin(r.overlap) == b)))
        .collect();
    let mut by_style_and_overlap = Vec::new();
    for s in &styles {
        for &b in &bins {
            let these = filter(&all, |r| &r.style == s && overlap_bin(r.overlap) == b);
            if !these.is_empty() {
                by_style_and_overlap.push(group(format!("{s}, {}", bin_name(b)), &these));
            }
        }
    }
    let mut counts: Vec<usize> = rows.iter().map(|r| r.robots).collect();
    counts.sort_unstable();
    counts.dedup();
    let by_robots = counts
        .iter()
        .map(|&n| group(format!("{n} robots"), &filter(&all, |r| r.robots == n)))
        .collect();
    // Per run, not per map: the run's first row carries its times.
    let firsts: Vec<&MapRow> = rows.iter().filter(|r| r.map == 1).collect();
    let median = |f: fn(&MapRow) -> f64| {
        let v: Vec<f64> = firsts.iter().map(|r| f(r)).collect();
        crate::score::median(&v).unwrap_or(0.0)
    };
    let misses = rows
        .iter()
        .filter(|r| r.wrong_accept() || (r.right && !r.accepted))
        .map(|r| {
            let what = if r.accepted {
                "accepted at a wrong pose"
            } else {
                "right pose declined"
            };
            format!(
                "{} map {}: {what} (overlap {:.2}, error {:.2} m {:.1}°): {}",
                r.run, r.map, r.overlap, r.error_m, r.error_deg, r.reason
            )
        })
        .collect();
    Summary {
        runs,
        failed_runs: failures.len(),
        all: group("all maps".into(), &all),
        by_style,
        by_overlap,
        by_style_and_overlap,
        by_robots,
        median_simulate_s: median(|r| r.simulate_s),
        median_merge_s: median(|r| r.merge_s),
        misses,
        failures,
    }
}

fn filter<'a>(rows: &[&'a MapRow], keep: impl Fn(&MapRow) -> bool) -> Vec<&'a MapRow> {
    rows.iter().copied().filter(|r| keep(r)).collect()
}

/// The summary as Markdown: one table of every group, then the misses and failures.
pub fn markdown(summary: &Summary) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} runs ({} failed); median per run: simulation {:.2} s, merge {:.2} s. A map is right \
         within {RIGHT_METRES} m (where its known centre lands) and {RIGHT_DEGREES}°; rates \
         are of all maps of the group, with Wilson 95 % intervals.\n",
        summary.runs, summary.failed_runs, summary.median_simulate_s, summary.median_merge_s
    );
    let _ = writeln!(
        s,
        "| group | maps | success (accepted, right) | wrong accepts | declined | right pose found |"
    );
    let _ = writeln!(s, "|---|---:|---|---|---|---|");
    let sections = [
        std::slice::from_ref(&summary.all),
        &summary.by_style,
        &summary.by_robots,
        &summary.by_overlap,
        &summary.by_style_and_overlap,
    ];
    for g in sections.iter().flat_map(|gs| gs.iter()) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} |",
            g.name,
            g.success.of,
            g.success.describe(),
            g.wrong_accept.describe(),
            g.declined.describe(),
            g.right_pose.describe()
        );
    }
    for (title, lines) in [
        (
            "Misses (replay with `mapmerge run DIR/runs/RUN/scenario.toml`)",
            &summary.misses,
        ),
        ("Failed runs", &summary.failures),
    ] {
        if !lines.is_empty() {
            let _ = writeln!(s, "\n### {title}\n");
            for l in lines {
                let _ = writeln!(s, "- {l}");
            }
        }
    }
    s
}

/// A point of a rate plot: `(x, rate, interval low, interval high)`.
pub type RatePoint = (f64, f64, f64, f64);

/// The points of the success-against-overlap plot: per series (every style, then all maps)
/// the bins' middles, success rates and intervals.
pub fn success_by_overlap(rows: &[MapRow]) -> Vec<(String, Vec<RatePoint>)> {
    let mut names: Vec<Option<String>> = styles_of(rows).into_iter().map(Some).collect();
    names.push(None);
    names
        .into_iter()
        .map(|style| {
            let points = (0..OVERLAP_BINS.len())
                .filter_map(|b| {
                    let these: Vec<&MapRow> = rows
                        .iter()
                        .filter(|r| overlap_bin(r.overlap) == b)
                        .filter(|r| style.as_ref().is_none_or(|s| &r.style == s))
                        .collect();
                    let (lo, hi) = bin_edges(b);
                    let rate = group(String::new(), &these).success;
                    (rate.of > 0).then_some(((lo + hi) / 2.0, rate.rate, rate.low, rate.high))
                })
                .collect();
            (style.unwrap_or_else(|| "all styles".into()), points)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(style: &str, overlap: f64, right: bool, accepted: bool) -> MapRow {
        MapRow {
            run: format!("{style}-1"),
            style: style.into(),
            arena_seed: 1,
            robots: 2,
            spread: 0.5,
            map: 1,
            overlap,
            found: Pose2::new(1.0, 2.0, 0.5),
            truth: Pose2::new(1.0, 2.0, 0.5),
            error_m: if right { 0.01 } else { 3.0 },
            error_deg: 0.1,
            right,
            accepted,
            confidence: 0.9,
            reason: "because".into(),
            features: None,
            simulate_s: 1.0,
            merge_s: 0.2,
        }
    }

    /// Wilson's interval against values computed by hand (and by R's `prop.test(correct =
    /// FALSE)`): 0 of 10 → [0, 27.8 %], 5 of 10 → [23.7, 76.3 %], 95 of 100 → [88.8, 97.8 %].
    #[test]
    fn wilson_intervals_match_known_values() {
        let close = |a: f64, b: f64| (a - b).abs() < 5e-4;
        let r = Rate::wilson(0, 10);
        assert!(r.low == 0.0 && close(r.high, 0.2775), "{r:?}");
        let r = Rate::wilson(5, 10);
        assert!(close(r.low, 0.2366) && close(r.high, 0.7634), "{r:?}");
        let r = Rate::wilson(95, 100);
        assert!(close(r.low, 0.8883) && close(r.high, 0.9785), "{r:?}");
        assert_eq!(Rate::wilson(0, 0).high, 1.0);
    }

    #[test]
    fn groups_count_successes_wrong_accepts_and_declines() {
        let rows = vec![
            row("yellow", 0.05, false, false),
            row("yellow", 0.5, true, true),
            row("red", 0.5, false, true),
            row("red", 0.9, true, false),
        ];
        let s = summarise(&rows, 4, vec!["red-9: arena failed".into()]);
        assert_eq!((s.all.success.count, s.all.success.of), (1, 4));
        assert_eq!(s.all.wrong_accept.count, 1);
        assert_eq!(s.all.declined.count, 2);
        assert_eq!(s.by_style.len(), 2);
        assert_eq!(s.by_style[1].name, "style red");
        assert_eq!(s.by_style[1].wrong_accept.count, 1);
        let names: Vec<&str> = s.by_overlap.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "overlap 0.00–0.10",
                "overlap 0.45–0.60",
                "overlap 0.80–1.00"
            ]
        );
        assert_eq!(s.misses.len(), 2, "{:?}", s.misses);
        let md = markdown(&s);
        assert!(
            md.contains("| all maps | 4 | 1/4 = 25.0 %") && md.contains("red-9"),
            "{md}"
        );
        let c = csv(&rows);
        assert_eq!(c.lines().count(), 5);
        assert!(c.starts_with("run,style,arena_seed") && c.contains(",0.5000,"));
        let plot = success_by_overlap(&rows);
        assert_eq!(plot.len(), 3);
        assert_eq!(plot[2].0, "all styles");
        assert_eq!(plot[2].1.len(), 3);
    }
}
