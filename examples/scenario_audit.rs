//! Runs scenarios and prints what decides whether their `[expect]` bounds are achievable:
//! per robot the final and worst odometry error, the coverage of its region, and the best
//! truncated-ψ alignment of its map against the world truth (offset from `frame_in_world`);
//! per map k > 0 its overlap with map 0 and its best alignment against map 0 (offset from
//! `relative_truth(k)`).
//!
//! `cargo run --release --example scenario_audit -- [--perfect] [--duration S] [FILE.toml …]`
//! (no file: the built-in default scenario).

use mapmerge::scenario::Scenario;
use mapmerge::sim::audit::{self, PoseWindow};
use mapmerge::sim::{NoObserver, simulate};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut files = Vec::new();
    let mut noise_free = false;
    let mut duration: Option<f64> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--perfect" => noise_free = true,
            "--duration" => {
                duration = Some(args.next().ok_or("--duration needs seconds")?.parse()?)
            }
            _ => files.push(a),
        }
    }
    let scenarios: Vec<(String, Scenario)> = if files.is_empty() {
        vec![("builtin:default".into(), Scenario::builtin_default())]
    } else {
        files
            .iter()
            .map(|f| Ok((f.clone(), Scenario::load(Path::new(f))?)))
            .collect::<Result<_, mapmerge::scenario::ScenarioError>>()?
    };
    let lattice = PoseWindow::default();
    for (name, mut s) in scenarios {
        if noise_free {
            s.sim = audit::with_perfect_sensors(s.sim);
        }
        if let Some(d) = duration {
            for r in &mut s.sim.robots {
                r.duration_s = d;
            }
        }
        let t = std::time::Instant::now();
        let out = simulate(&s.sim, &mut NoObserver)?;
        println!("== {name}: simulated in {:.2} s", t.elapsed().as_secs_f64());
        let res = out.resolution;
        for (k, r) in out.robots.iter().enumerate() {
            let (fe, fr) = audit::final_odometry_error(r).unwrap_or((f64::NAN, f64::NAN));
            let (me, mr) = audit::max_odometry_error(r);
            let cov = audit::region_coverage(&out.truth, r, s.sim.robots[k].region.as_ref());
            let a = audit::alignment_to_truth(&out, k, &lattice)?;
            println!(
                "  {:<6} odo final {:.3} m {:.2}°, max {:.3} m {:.2}°; coverage {:.0} %; vs truth: off ({}, {}) cells {:.2}° ({:.3} m)",
                r.name,
                fe,
                fr.to_degrees(),
                me,
                mr.to_degrees(),
                100.0 * cov,
                a.offset_cells[0],
                a.offset_cells[1],
                a.offset_angle.to_degrees(),
                a.translation_error_m(res),
            );
        }
        for k in 1..out.robots.len() {
            let rel = out.relative_truth(k);
            let ov = audit::overlap_fraction(&out.robots[0].map, &out.robots[k].map, &rel);
            let a = audit::alignment_to_map0(&out, k, &lattice)?;
            println!(
                "  map {k} vs map 0: overlap {:.0} %; best off ({}, {}) cells {:.2}° ({:.3} m)",
                100.0 * ov,
                a.offset_cells[0],
                a.offset_cells[1],
                a.offset_angle.to_degrees(),
                a.translation_error_m(res),
            );
        }
    }
    Ok(())
}
