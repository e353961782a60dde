//! Where the real development maps are, for tests and benchmarks: `../shared/data/real`
//! beside the crate, or the folder `MAPMERGE_REAL_DATA` names. Their licences keep them out
//! of the repository; without them the real-map tests skip with a message, except under CI
//! (`CI` set), where the data is present and its absence is a failure.

use std::path::PathBuf;

/// The variable that names the real-data folder (the one holding `carpin/` and
/// `halmstad-e5/`) when it is not `../shared/data/real` beside the crate.
pub const REAL_DATA_VAR: &str = "MAPMERGE_REAL_DATA";

/// The real-data folder, when it holds both sources (`carpin/robot0.yaml` and
/// `halmstad-e5/E5_01.yaml`); `None` with a message on stderr when it does not.
///
/// # Panics
/// When the data is absent while `CI` is set.
pub fn real_data_dir() -> Option<PathBuf> {
    let d = std::env::var_os(REAL_DATA_VAR)
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/real"))
        });
    if d.join("carpin/robot0.yaml").is_file() && d.join("halmstad-e5/E5_01.yaml").is_file() {
        return Some(d);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "CI is set but the real data {} is absent (set {REAL_DATA_VAR} to its folder)",
        d.display()
    );
    eprintln!(
        "skipping: the real data {} is absent (set {REAL_DATA_VAR} to its folder)",
        d.display()
    );
    None
}

/// The four Carpin laser runs (`robot0.yaml` … `robot3.yaml`): `carpin/` of
/// [`real_data_dir`].
///
/// # Panics
/// When the data is absent while `CI` is set.
pub fn carpin_dir() -> Option<PathBuf> {
    real_data_dir().map(|d| d.join("carpin"))
}
