//! Any text as a config file: the TOML parser, the merge over the paper defaults, the
//! typed reading and the range checks. The property: a config or an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use xsycon_core::Config;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(table) = text.parse::<toml::Table>() else { return };
    if let Ok(cfg) = Config::from_table(table) {
        let _ = cfg.validate();
    }
});
