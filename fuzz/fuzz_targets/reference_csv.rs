//! Any bytes as a BehaviorSpace table (`xsycon validate --reference`). The property: the
//! runs or an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::io::Write;
use xsycon_core::reference::read_behaviorspace;

fuzz_target!(|data: &[u8]| {
    let mut file = tempfile::NamedTempFile::new().expect("a temporary file");
    file.write_all(data).expect("written");
    let _ = read_behaviorspace(file.path());
});
