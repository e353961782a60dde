//! The application commands: one public function per `mapmerge` command, taking a typed
//! options struct and returning a report or an error that names the file or key concerned.
//! The command line (`src/main.rs`) only parses arguments, calls these and prints; the
//! pipeline stages they use (`sim`, `merge`, `search`, `metric`, …) live beside this module.

pub mod arena;
pub mod benchmark;
pub mod evaluate;
pub mod inspect;
pub mod merge_files;
pub mod pictures;
pub mod progress;
pub mod run;
pub mod simulate;
pub mod simulation_files;
pub mod sweep;

pub use arena::{ArenaCommandError, ArenaCommandOptions, ArenaCommandReport, arena};
pub use benchmark::{BenchCommandOptions, BenchReport, CasesOptions, bench, cases};
pub use evaluate::{EvalOptions, EvalReport, eval};
pub use inspect::{InfoReport, PsiCommandError, PsiCommandReport, PsiOptions, info, psi};
pub use merge_files::{MergeFilesError, MergeFilesOptions, MergeFilesReport, merge_files};
pub use pictures::{PicturesOptions, pictures};
pub use simulate::{SimulateError, SimulateOptions, SimulateReport, run_simulate};
