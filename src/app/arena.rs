//! `mapmerge arena`: generate a RoboCup-Rescue-like arena ([`crate::arena`]) and write it as a
//! world file, and optionally its truth grid as a ROS map, atomically.

use crate::arena::{
    Arena, ArenaError, ArenaOptions, Reachability, check_reachable, generate, to_toml,
};
use crate::grid::ros::{RosMapError, image_path_for, save_map};
use crate::io::{OutputError, check_writable, same_file, write_bytes};
use crate::sim::world::World;
use std::path::PathBuf;
use thiserror::Error;

/// Errors of the `arena` command.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ArenaCommandError {
    /// The options are out of range or no layout passed the checks.
    #[error(transparent)]
    Arena(#[from] ArenaError),
    /// `--resolution` is out of range.
    #[error("--resolution {0}: expected a number of metres per cell from 0.01 to 1")]
    Resolution(f64),
    /// Two outputs name the same file.
    #[error(
        "{0} is named twice as an output (the world file, the map's YAML and its image must differ)"
    )]
    SameOutput(PathBuf),
    /// An output cannot be written.
    #[error(transparent)]
    Output(#[from] OutputError),
    /// The ROS map cannot be written.
    #[error(transparent)]
    Map(#[from] RosMapError),
    /// The generated text does not load back (a bug of the generator).
    #[error("the generated world does not load back: {0}")]
    Reload(String),
}

/// What `mapmerge arena` is asked to do.
#[derive(Debug, Clone)]
pub struct ArenaCommandOptions {
    /// Seed, size and style.
    pub arena: ArenaOptions,
    /// The world file to write.
    pub out: PathBuf,
    /// Also write the truth grid as a ROS map: this YAML and `<stem>.pgm` beside it.
    pub image: Option<PathBuf>,
    /// The ROS map's resolution, metres per cell.
    pub resolution: f64,
}

/// What `mapmerge arena` did.
#[derive(Debug, Clone)]
pub struct ArenaCommandReport {
    /// The arena generated.
    pub arena: Arena,
    /// Its reachability, as checked.
    pub reach: Reachability,
    /// Files written, in order.
    pub written: Vec<PathBuf>,
    /// Time spent generating and checking, seconds.
    pub generation_s: f64,
}

impl ArenaCommandReport {
    /// A few lines for the terminal: what was written, the rooms, obstacles and reachable area.
    pub fn summary(&self) -> String {
        let a = &self.arena;
        let s = &a.spec;
        let rooms = a.rooms.iter().filter(|r| !r.corridor).count();
        let corridor = if a.rooms.iter().any(|r| r.corridor) {
            " and a corridor"
        } else {
            ""
        };
        let mut t = format!(
            "{} arena {} m × {} m, seed {}: {rooms} room{}{corridor}, {} wall pieces, {} boxes, {} polygons; starts {}\n",
            a.options.style,
            a.options.size[0],
            a.options.size[1],
            a.options.seed,
            if rooms == 1 { "" } else { "s" },
            s.walls.len(),
            s.boxes.len(),
            s.polygons.len(),
            match (a.rooms.first(), a.rooms.last()) {
                (Some(f), Some(l)) if a.rooms.len() > 1 => format!("{} … {}", f.name, l.name),
                (Some(f), _) => f.name.clone(),
                _ => "none".into(),
            }
        );
        t += &format!(
            "reachable: {:.1} m² of {:.1} m² free for a robot centre ({:.2} m clearance), every free region; generated in {:.3} s\n",
            self.reach.reachable_m2, self.reach.free_m2, self.reach.clearance_m, self.generation_s
        );
        for f in &self.written {
            t += &format!("wrote {}\n", f.display());
        }
        t
    }
}

/// Runs `mapmerge arena`: checks the outputs can be written, generates the arena, writes the
/// world file and (with `image`) the ROS map of its truth grid. Every file is written
/// atomically; on an error before writing nothing is written.
pub fn arena(options: &ArenaCommandOptions) -> Result<ArenaCommandReport, ArenaCommandError> {
    let r = options.resolution;
    if !(r.is_finite() && (0.01..=1.0).contains(&r)) {
        return Err(ArenaCommandError::Resolution(r));
    }
    let mut outputs: Vec<PathBuf> = vec![options.out.clone()];
    if let Some(yaml) = &options.image {
        outputs.push(yaml.clone());
        outputs.push(image_path_for(yaml));
    }
    for (k, p) in outputs.iter().enumerate() {
        if outputs[..k].iter().any(|q| same_file(p, q)) {
            return Err(ArenaCommandError::SameOutput(p.clone()));
        }
        check_writable(p)?;
    }
    let started = std::time::Instant::now();
    let arena = generate(&options.arena)?;
    let text = to_toml(&arena);
    let world = World::from_toml_str(&text, &options.out.display().to_string())
        .map_err(|e| ArenaCommandError::Reload(e.to_string()))?;
    let reach = check_reachable(&world)?;
    let generation_s = started.elapsed().as_secs_f64();
    let mut written = Vec::new();
    if let Some(yaml) = &options.image {
        save_map(&world.truth_grid(r), yaml)?;
        written.push(image_path_for(yaml));
        written.push(yaml.clone());
    }
    write_bytes(&options.out, text.as_bytes())?;
    written.push(options.out.clone());
    Ok(ArenaCommandReport {
        arena,
        reach,
        written,
        generation_s,
    })
}
