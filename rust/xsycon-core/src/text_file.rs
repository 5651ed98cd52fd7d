//! Reading the text files a user names: configs, sweeps, maps and beacon lists, and the
//! tables (CSV) read line by line.

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// The longest text file read, far more than any of them needs (a 2049 x 2049 map is
/// 4 MiB): a limit, so that a device such as /dev/zero given as a config is refused in a
/// moment instead of read forever into memory. A pipe is read like a file, up to it.
pub const TEXT_FILE_LIMIT: u64 = 64 << 20;

/// The text of the file at `path`. A file longer than [`TEXT_FILE_LIMIT`] or not UTF-8 is
/// refused with `refuse(why)`, the caller's message of what it expected; an error of the
/// system (no such file, a folder) names the path.
pub fn read_text(path: &Path, refuse: impl Fn(&str) -> Error) -> Result<String> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::new();
    file.take(TEXT_FILE_LIMIT + 1).read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    if bytes.len() as u64 > TEXT_FILE_LIMIT {
        return Err(refuse(&format!("longer than {} MiB", TEXT_FILE_LIMIT >> 20)));
    }
    String::from_utf8(bytes).map_err(|_| refuse("not text (not UTF-8)"))
}

/// Whether `path` is a device or a socket: not a file, and for a reader of lines maybe
/// endless (/dev/zero has no line end). A regular file or a pipe (`<(zcat runs.csv.gz)`)
/// is not; a path that cannot be looked up is left to the open to name.
#[cfg(unix)]
pub fn is_special_file(path: &Path) -> bool {
    use std::os::unix::fs::FileTypeExt;
    std::fs::metadata(path).is_ok_and(|m| {
        let t = m.file_type();
        t.is_char_device() || t.is_block_device() || t.is_socket()
    })
}

/// Elsewhere only what is neither a file nor a folder.
#[cfg(not(unix))]
pub fn is_special_file(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refuse(why: &str) -> Error {
        Error::config(format!("x: {why}; expected a TOML file"))
    }

    /// An endless device is refused once the limit is read, not read forever.
    #[cfg(unix)]
    #[test]
    fn an_endless_device_is_refused_at_the_limit() {
        let e = read_text(Path::new("/dev/zero"), refuse).unwrap_err().to_string();
        assert!(e.contains("longer than 64 MiB; expected a TOML file"), "{e}");
    }

    #[test]
    fn text_is_read_whole_and_binary_refused() {
        let dir = std::env::temp_dir().join(format!("xsycon-text-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (text, binary) = (dir.join("a.toml"), dir.join("b.png"));
        std::fs::write(&text, "kappa = 1.2\n").unwrap();
        std::fs::write(&binary, [0x89, b'P', b'N', b'G', 0xff, 0xfe]).unwrap();
        assert_eq!(read_text(&text, refuse).unwrap(), "kappa = 1.2\n");
        let e = read_text(&binary, refuse).unwrap_err().to_string();
        assert!(e.contains("not text (not UTF-8)"), "{e}");
        let e = read_text(&dir, refuse).unwrap_err().to_string();
        assert!(e.starts_with(&dir.display().to_string()), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn devices_are_special_and_files_and_pipes_are_not() {
        assert!(is_special_file(Path::new("/dev/zero")));
        assert!(!is_special_file(Path::new("Cargo.toml")));
        assert!(!is_special_file(Path::new("no/such/file")));
        let fifo = std::env::temp_dir().join(format!("xsycon-fifo-{}", std::process::id()));
        let made = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
        assert!(made.success());
        assert!(!is_special_file(&fifo));
        std::fs::remove_file(&fifo).unwrap();
    }
}
