//! What a `fewha simulate --out` directory holds, and how a previous run's directory is
//! recognised (the only kind `--force` replaces).
//!
//! A directory is a previous fewha run when
//!
//! 1. it holds `summary.json`, a JSON object whose `provenance.fewha_version` is a string
//!    (every summary fewha has written carries it), and
//! 2. every entry in it is a file a run writes ([`RUN_FILES`]): a directory with anything
//!    else in it (notes, a thesis, a subdirectory) is never deleted, even with `--force`.

use std::fs;
use std::path::Path;

/// Every name a run directory can hold.
pub const RUN_FILES: &[&str] = &[
    "summary.json",
    "scenario.toml",
    "slopes.fits",
    "commands.fits",
    "residuals.fits",
    "psf.fits",
    "maps.fits",
    "strehl.fits",
    "strehl_map.png",
    "rms.png",
    "residual_maps.png",
    "mean_residual_maps.png",
    "dm_surfaces.png",
];

/// `Ok` when `dir` is a previous fewha run's directory; otherwise why not.
pub fn previous_run(dir: &Path) -> Result<(), String> {
    let entries = fs::read_dir(dir).map_err(|e| format!("cannot list it: {e}"))?;
    for entry in entries {
        let entry = entry.map_err(|e| format!("cannot list it: {e}"))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        let plain = entry.file_type().map(|t| t.is_file()).unwrap_or(false);
        if !plain || !RUN_FILES.contains(&name.as_ref()) {
            return Err(format!("it holds {name:?}, which no fewha run writes"));
        }
    }
    let summary = dir.join("summary.json");
    // A summary is a few hundred KiB at most; anything larger is not one.
    let meta = fs::metadata(&summary).map_err(|_| "it has no summary.json".to_string())?;
    if meta.len() > 64 << 20 {
        return Err("its summary.json is too large to be a fewha summary".into());
    }
    let text = fs::read_to_string(&summary).map_err(|e| format!("cannot read its summary.json: {e}"))?;
    let json: serde_json::Value =
        serde_json::from_str(&text).map_err(|_| "its summary.json is not a fewha summary (not JSON)".to_string())?;
    if json.pointer("/provenance/fewha_version").and_then(|v| v.as_str()).is_none() {
        return Err("its summary.json has no provenance.fewha_version: not a fewha summary".into());
    }
    Ok(())
}
