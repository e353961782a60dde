//! `mapmerge merge`: merge ROS map files whose relative poses are unknown, check every output
//! path before the search, write the merged map, its pictures and a recording, and report.

use crate::geometry::Pose2;
use crate::grid::PALETTE;
use crate::grid::{BeliefGrid, ros};
use crate::io::{OutputError, check_writable, ensure_not_input, same_file};
use crate::merge::{MergeError, MergeOptions, MergeOutcome, merge_maps};
use crate::metric::MetricError;
use crate::picture::{PngError, overlay_image, save_overlay_png, save_png};
use crate::record::{RecordError, Recorder};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// What `mapmerge merge` is asked to do.
#[derive(Debug, Clone)]
pub struct MergeFilesOptions {
    /// The maps (ROS map_server YAML files), at least two; the first is the reference frame.
    pub maps: Vec<PathBuf>,
    /// The merge's strategy, budget, seed and acceptance.
    pub merge: MergeOptions,
    /// Write the merged map here as a ROS map (this YAML and `<stem>.pgm` beside it).
    pub out: Option<PathBuf>,
    /// Write a picture of the merged map here, and the overlay `<stem>.overlay.png` beside it.
    pub png: Option<PathBuf>,
    /// Write a rerun recording of the searches and the result here.
    pub rrd: Option<PathBuf>,
}

/// Errors of `mapmerge merge`; each names the file (and the option) concerned. None leaves a
/// file behind.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum MergeFilesError {
    /// Fewer than two maps were given.
    #[error("`mapmerge merge` needs at least two maps, got {given}")]
    TooFewMaps {
        /// How many were given.
        given: usize,
    },
    /// A map could not be loaded (the message names the file and the key).
    #[error(transparent)]
    Map(#[from] ros::RosMapError),
    /// A map has no known cell.
    #[error("{}: the map has no free and no occupied cell, nothing to match", .path.display())]
    Empty {
        /// The map's YAML file.
        path: PathBuf,
    },
    /// An output path cannot be written, or is an input.
    #[error("{option}: {source}")]
    Output {
        /// The option naming the output (`--out`, `--png (its overlay)`, …).
        option: &'static str,
        /// Why.
        source: OutputError,
    },
    /// Two outputs name one file.
    #[error("{option} and {other} both name {}: give them different files", .path.display())]
    SameOutput {
        /// The later option.
        option: &'static str,
        /// The earlier option.
        other: &'static str,
        /// The file both name.
        path: PathBuf,
    },
    /// The merge failed on one map.
    #[error("{}: {source}", .path.display())]
    MapMerge {
        /// The map's YAML file.
        path: PathBuf,
        /// Why.
        source: MetricError,
    },
    /// The merge failed.
    #[error("merging: {0}")]
    Merge(MergeError),
    /// A picture could not be written.
    #[error(transparent)]
    Png(#[from] PngError),
    /// The recording failed.
    #[error(transparent)]
    Record(#[from] RecordError),
}

/// What `mapmerge merge` did.
#[derive(Debug, Clone)]
pub struct MergeFilesReport {
    /// The input maps, in input order.
    pub maps: Vec<PathBuf>,
    /// The options the merge ran with.
    pub options: MergeOptions,
    /// The merge's result.
    pub outcome: MergeOutcome,
    /// The files written.
    pub written: Vec<PathBuf>,
    /// Wall time of loading the inputs and of writing the outputs, seconds.
    pub io_seconds: [f64; 2],
}

/// Names of the overlay colours of [`PALETTE`], in order.
pub const COLOUR_NAMES: [&str; 8] = [
    "red", "blue", "green", "orange", "purple", "brown", "pink", "teal",
];
const _: () = assert!(COLOUR_NAMES.len() == PALETTE.len());

/// The overlay picture written beside `--png FILE`: `<stem>.overlay.png`.
pub fn overlay_path_for(png: &Path) -> PathBuf {
    png.with_extension("overlay.png")
}

/// Runs `mapmerge merge`: loads and checks every input, checks every output path, merges,
/// then writes the outputs (each atomically, never over an input).
pub fn merge_files(options: &MergeFilesOptions) -> Result<MergeFilesReport, MergeFilesError> {
    if options.maps.len() < 2 {
        return Err(MergeFilesError::TooFewMaps {
            given: options.maps.len(),
        });
    }
    // Inputs: every YAML and the image it names; each load error names its file.
    let t_load = std::time::Instant::now();
    let mut maps: Vec<BeliefGrid> = Vec::with_capacity(options.maps.len());
    let mut inputs: Vec<PathBuf> = Vec::new();
    for path in &options.maps {
        maps.push(ros::load_map(path)?);
        inputs.push(path.clone());
        inputs.push(ros::read_map_yaml(path)?.image);
    }
    for (path, m) in options.maps.iter().zip(&maps) {
        if m.counts().known() == 0 {
            return Err(MergeFilesError::Empty { path: path.clone() });
        }
    }
    check_outputs(options, &inputs)?;
    // The outputs locked for this merge until it returns: a second merge writing the same
    // files at once is refused rather than mixing a map's YAML and image.
    let mut locks = Vec::new();
    for (option, path) in [("--out", &options.out), ("--png", &options.png)] {
        if let Some(p) = path {
            let lock = crate::io::lock_output(p)
                .map_err(|source| MergeFilesError::Output { option, source })?;
            locks.push(lock);
        }
    }
    let load = t_load.elapsed().as_secs_f64();

    let recorder = options.rrd.as_deref().map(Recorder::create).transpose()?;
    let result = merge_and_write(options, &maps, recorder.as_ref());
    let (outcome, mut written, mut write) = match result {
        Ok(r) => r,
        Err(e) => {
            if let Some(r) = recorder {
                r.discard();
            }
            return Err(e);
        }
    };
    let mut report = MergeFilesReport {
        maps: options.maps.clone(),
        options: options.merge,
        outcome,
        written: Vec::new(),
        io_seconds: [load, 0.0],
    };
    if let Some(r) = recorder {
        let t_record = std::time::Instant::now();
        if let Err(e) = record_merge(&r, &report, &maps) {
            r.discard();
            return Err(e.into());
        }
        written.push(r.finish()?);
        write += t_record.elapsed().as_secs_f64();
    }
    report.written = written;
    report.io_seconds[1] = write;
    Ok(report)
}

/// Fails unless every output can be written, is no input and names a file no other output
/// names: checked before the search, so that a bad path fails at once.
fn check_outputs(options: &MergeFilesOptions, inputs: &[PathBuf]) -> Result<(), MergeFilesError> {
    let mut outputs: Vec<(&'static str, PathBuf)> = Vec::new();
    if let Some(out) = &options.out {
        outputs.push(("--out", out.clone()));
        outputs.push(("--out (its image)", ros::image_path_for(out)));
    }
    if let Some(png) = &options.png {
        outputs.push(("--png", png.clone()));
        outputs.push(("--png (its overlay)", overlay_path_for(png)));
    }
    if let Some(rrd) = &options.rrd {
        outputs.push(("--rrd", rrd.clone()));
    }
    let input_refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    for (k, (option, path)) in outputs.iter().enumerate() {
        let output = |source| MergeFilesError::Output { option, source };
        ensure_not_input(path, &input_refs).map_err(output)?;
        if let Some((other, _)) = outputs[..k].iter().find(|(_, p)| same_file(p, path)) {
            return Err(MergeFilesError::SameOutput {
                option,
                other,
                path: path.clone(),
            });
        }
        check_writable(path).map_err(output)?;
    }
    Ok(())
}

/// Runs the merge and writes `out` and `png`; returns the outcome, the files written and the
/// time writing them took, seconds.
fn merge_and_write(
    options: &MergeFilesOptions,
    maps: &[BeliefGrid],
    recorder: Option<&Recorder>,
) -> Result<(MergeOutcome, Vec<PathBuf>, f64), MergeFilesError> {
    let outcome = match recorder {
        Some(r) => merge_maps(maps, &options.merge, Some(&mut r.merge_observer())),
        None => merge_maps(maps, &options.merge, None),
    }
    .map_err(|e| match e {
        MergeError::Map { index, source } => MergeFilesError::MapMerge {
            path: options.maps[index].clone(),
            source,
        },
        other => MergeFilesError::Merge(other),
    })?;
    let t_write = std::time::Instant::now();
    let mut written = Vec::new();
    if let Some(out) = &options.out {
        ros::save_map(&outcome.merged, out)?;
        written.push(ros::image_path_for(out));
        written.push(out.clone());
    }
    if let Some(png) = &options.png {
        save_png(&outcome.merged, png)?;
        written.push(png.clone());
        let overlay = overlay_path_for(png);
        let labels = layer_labels(&options.maps, &outcome);
        let labels: Vec<&str> = labels.iter().map(String::as_str).collect();
        save_overlay_png(&merged_layers(maps, &outcome), &labels, &overlay)?;
        written.push(overlay);
    }
    Ok((outcome, written, t_write.elapsed().as_secs_f64()))
}

/// The accepted maps and their found poses, in input order (map 0 first).
fn merged_layers<'a>(
    maps: &'a [BeliefGrid],
    outcome: &MergeOutcome,
) -> Vec<(&'a BeliefGrid, Pose2)> {
    maps.iter()
        .zip(&outcome.maps)
        .filter(|(_, m)| m.accepted)
        .map(|(g, m)| (g, m.transform))
        .collect()
}

/// The overlay legend's labels of the accepted maps: `map k FILE`.
fn layer_labels(files: &[PathBuf], outcome: &MergeOutcome) -> Vec<String> {
    files
        .iter()
        .zip(&outcome.maps)
        .enumerate()
        .filter(|(_, (_, m))| m.accepted)
        .map(|(k, (f, _))| {
            let name = f.file_name().map_or(f.as_os_str(), |n| n);
            format!("map {k} {}", name.to_string_lossy())
        })
        .collect()
}

/// Logs the result into the recording: the merged map (in map 0's frame), the overlay of the
/// merged inputs, the found poses and the text summary.
fn record_merge(
    r: &Recorder,
    report: &MergeFilesReport,
    maps: &[BeliefGrid],
) -> Result<(), RecordError> {
    let outcome = &report.outcome;
    r.log_grid("result/merged", &outcome.merged, &Pose2::IDENTITY)?;
    if let Ok(img) = overlay_image(&merged_layers(maps, outcome)) {
        r.log_image("result/overlay", &img)?;
    }
    for (k, m) in outcome.maps.iter().enumerate() {
        let state = if m.accepted { "found" } else { "declined" };
        r.log_poses(
            &format!("result/poses/map{k}"),
            &[(m.transform, format!("map{k} {state}"))],
            k,
        )?;
    }
    r.log_markdown(
        "result/summary",
        &format!(
            "# mapmerge merge\n\n```text\n{}```\n",
            report.summary_text(false)
        ),
    )
}

impl MergeFilesReport {
    /// The indices of the declined maps.
    pub fn declined(&self) -> Vec<usize> {
        (0..self.outcome.maps.len())
            .filter(|&k| !self.outcome.maps[k].accepted)
            .collect()
    }

    /// The `--json` object (keys in docs/usage.md).
    pub fn json(&self) -> serde_json::Value {
        let pose = |p: &Pose2| serde_json::json!({"x": p.x, "y": p.y, "theta": p.theta});
        let m = &self.outcome.maps;
        serde_json::json!({
            "algorithm": self.options.algorithm.name(),
            "maps": self.maps.iter().map(|p| p.to_string_lossy()).collect::<Vec<_>>(),
            "transforms": m.iter().map(|o| pose(&o.transform)).collect::<Vec<_>>(),
            "accepted": m.iter().map(|o| o.accepted).collect::<Vec<_>>(),
            "omega": m.iter().map(|o| o.omega).collect::<Vec<_>>(),
            "confidence": m.iter().map(|o| o.confidence).collect::<Vec<_>>(),
            "psi": m.iter().map(|o| o.psi).collect::<Vec<_>>(),
            "evaluations": self.outcome.evaluations,
            "seconds": self.outcome.seconds,
            "overlap": m.iter().map(|o| o.overlap).collect::<Vec<_>>(),
            "matched_to": m.iter().map(|o| o.matched_to).collect::<Vec<_>>(),
            "reasons": m.iter().map(|o| o.reason.as_str()).collect::<Vec<_>>(),
            "order": self.outcome.order,
            "pairs": self.outcome.pairs.iter().map(|p| serde_json::json!({
                "i": p.i,
                "j": p.j,
                "pose": pose(&p.pose),
                "omega": p.evaluation.omega,
                "overlap": p.overlap_fraction,
                "confidence": p.confidence,
                "features": p.evidence.features(),
                "evidence": p.evidence,
                "accepted": p.accepted,
                "reason": p.reason,
                "unfinished": p.unfinished,
            })).collect::<Vec<_>>(),
            "time_limit": self.options.time_limit,
            "memory_estimate_mb": self.outcome.memory_estimate_mb,
            "max_memory_mb": self.options.max_memory_mb,
            "budget": self.options.budget,
            "seed": self.options.seed,
            "written": self.written.iter().map(|p| p.to_string_lossy()).collect::<Vec<_>>(),
            "stages": self.stages(),
        })
    }

    /// Wall time of every stage, seconds, as a JSON object: `load` (reading
    /// and checking the inputs), the merge's [`StageTimes`](crate::merge::StageTimes), and
    /// `write` (the merged map, its pictures and the recording).
    pub fn stages(&self) -> serde_json::Value {
        let mut stages = serde_json::Map::new();
        stages.insert("load".into(), self.io_seconds[0].into());
        for (name, seconds) in self.outcome.times.named() {
            stages.insert(name.into(), seconds.into());
        }
        stages.insert("write".into(), self.io_seconds[1].into());
        serde_json::Value::Object(stages)
    }

    /// One line per pairwise search that stopped before it finished: at the time limit (its
    /// pose is the best found, not proven optimal, with branch-and-bound's gap), or declined
    /// before the exact search ran.
    pub fn unfinished_notes(&self) -> String {
        let limit = self.options.time_limit.unwrap_or(0.0);
        let mut s = String::new();
        for p in &self.outcome.pairs {
            let Some(u) = p.unfinished else { continue };
            if u.cause == crate::search::StopCause::DeclinedBeforeProof {
                s += &format!(
                    "map {} in map {}: declined on the default search's pose (confidence {:.1e}, \
                     below {}); the exact search was not run (--exact-min-confidence)\n",
                    p.j,
                    p.i,
                    p.confidence,
                    self.options.exact_gate()
                );
                continue;
            }
            let gap = u.gap.map_or(String::new(), |g| {
                format!(" (the lattice optimum is within {g:.3} of its ψ)")
            });
            s += &format!(
                "the search of map {} in map {} stopped at the time limit ({limit} s): its pose \
                 is the best found, not proven optimal{gap}\n",
                p.j, p.i
            );
        }
        s
    }

    /// The text report: one line per map, then what was declined.
    pub fn summary(&self) -> String {
        self.summary_text(true)
    }

    /// [`Self::summary`], with the merge's wall time or without it (the recording's summary:
    /// a recording holds only what the same inputs and seed determine).
    pub fn summary_text(&self, with_time: bool) -> String {
        let outcome = &self.outcome;
        let n = outcome.maps.len();
        let time = if with_time {
            format!(" in {:.2} s", outcome.seconds)
        } else {
            String::new()
        };
        let mut s = format!(
            "{n} maps, {} (budget {}, seed {}): {} ψ evaluations{time}\n",
            self.options.algorithm, self.options.budget, self.options.seed, outcome.evaluations,
        );
        let mut colour = 0;
        for (k, m) in outcome.maps.iter().enumerate() {
            let file = self.maps[k].display();
            let t = &m.transform;
            let shade = if m.accepted {
                colour += 1;
                format!(
                    ", {} in the overlay",
                    COLOUR_NAMES[(colour - 1) % COLOUR_NAMES.len()]
                )
            } else {
                String::new()
            };
            if k == 0 {
                s += &format!("map 0 {file}: the reference frame{shade}\n");
                continue;
            }
            let pose = format!(
                "x = {:.3} m, y = {:.3} m, θ = {:.2}° ({:.4} rad)",
                t.x,
                t.y,
                t.theta.to_degrees(),
                t.theta
            );
            if m.accepted {
                let via = m
                    .matched_to
                    .map_or(String::new(), |j| format!(" via map {j}"));
                s += &format!(
                    "map {k} {file}: merged at {pose}{via}{shade}; ψ {:.3}; {}\n",
                    m.psi, m.reason
                );
            } else {
                s += &format!(
                    "map {k} {file}: DECLINED, not merged (best guess {pose}): {}\n",
                    m.reason
                );
            }
        }
        s += &self.unfinished_notes();
        let declined = outcome.maps.iter().filter(|m| !m.accepted).count();
        if declined > 0 {
            s += &format!("{declined} of {n} maps declined, left out of the merged map\n");
        } else {
            s += &format!("all {n} maps merged\n");
        }
        s
    }
}
