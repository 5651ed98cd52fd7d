//! Any text as a sweep file, with the second half of the bytes as `--set` overrides: the
//! spec, its settings, its columns and its description. The property: an error, never a
//! panic, and never an unbounded amount of work before it (the settings are capped).
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use xsycon_core::config::{overrides_table, parse_override};
use xsycon_core::sweep::SweepSpec;

/// Where a sweep's `base` is found: the shipped configs, so `base = "paper.toml"` loads.
const CONFIGS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../xsycon_env/configs");

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let (file, sets) = text.split_once("\n---\n").unwrap_or((text, ""));
    let Ok(table) = file.parse::<toml::Table>() else { return };
    let Ok(mut spec) = SweepSpec::from_table(table, Path::new(CONFIGS)) else { return };
    let overrides: Result<Vec<_>, _> = sets.lines().map(parse_override).collect();
    if let Ok(items) = overrides {
        if !items.is_empty() {
            match overrides_table(items).and_then(|t| spec.with_overrides(t)) {
                Ok(s) => spec = s,
                Err(_) => return,
            }
        }
    }
    let _ = spec.columns();
    let _ = spec.description();
    for setting in spec.settings_iter().take(64) {
        let _ = setting;
    }
});
