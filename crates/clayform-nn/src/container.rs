//! The file layout of every trained model and checkpoint: `magic`, the header's length (u32,
//! little-endian), the header (JSON: the format number, the writer, what the caller puts in it,
//! and the length and sha256 of every section), then the sections back to back. Reading checks
//! all of those, so that a file of another kind, another format or one cut short is refused
//! with what is wrong instead of loading garbage; writing goes through a temporary file renamed
//! into place, so that an interrupted write never leaves a file that looks complete.

use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

/// Why a file cannot be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ContainerError {
    /// The file is not one of ours, or not this one.
    #[error("{path}: {why}")]
    File {
        /// The file.
        path: String,
        /// What is wrong with it.
        why: String,
    },
    /// Reading or writing failed.
    #[error("{0}")]
    Io(String),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Section {
    name: String,
    bytes: u64,
    sha256: String,
}

fn hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn bad(path: &Path, why: impl Into<String>) -> ContainerError {
    ContainerError::File {
        path: path.display().to_string(),
        why: why.into(),
    }
}

/// Writes `header` (a JSON object; `format` and `sections` are added) and `sections`.
pub fn write(
    path: &Path,
    magic: &[u8],
    format: u32,
    header: serde_json::Value,
    sections: &[(&str, &[u8])],
) -> Result<(), ContainerError> {
    let mut header = match header {
        serde_json::Value::Object(m) => m,
        _ => return Err(bad(path, "the header must be a JSON object")),
    };
    header.insert("format".into(), format.into());
    let list: Vec<Section> = sections
        .iter()
        .map(|(name, b)| Section {
            name: name.to_string(),
            bytes: b.len() as u64,
            sha256: hex(b),
        })
        .collect();
    header.insert(
        "sections".into(),
        serde_json::to_value(list).map_err(|e| bad(path, e.to_string()))?,
    );
    let json = serde_json::to_vec(&header).map_err(|e| bad(path, e.to_string()))?;
    let total: usize = sections.iter().map(|(_, b)| b.len()).sum();
    let mut out = Vec::with_capacity(magic.len() + 4 + json.len() + total);
    out.extend_from_slice(magic);
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(&json);
    for (_, b) in sections {
        out.extend_from_slice(b);
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| ContainerError::Io(format!("{}: {e}", dir.display())))?;
    }
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, &out)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| ContainerError::Io(format!("{}: {e}", path.display())))
}

/// A read file: its header (with `format` and `sections`) and its sections by name, in order.
#[derive(Debug)]
pub struct Contents {
    /// The header object.
    pub header: serde_json::Value,
    /// `(name, bytes)` of every section.
    pub sections: Vec<(String, Vec<u8>)>,
}

impl Contents {
    /// The section called `name`.
    pub fn section(&self, name: &str) -> Option<&[u8]> {
        self.sections
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| &b[..])
    }
}

/// Reads a file written by [`write()`] with the same `magic` (named `what` in errors) and
/// `format`, checking every section's length and checksum.
pub fn read(
    path: &Path,
    magic: &[u8],
    format: u32,
    what: &str,
) -> Result<Contents, ContainerError> {
    let bytes =
        std::fs::read(path).map_err(|e| ContainerError::Io(format!("{}: {e}", path.display())))?;
    if bytes.len() < magic.len() + 4 || &bytes[..magic.len()] != magic {
        return Err(bad(path, format!("not a {what} file")));
    }
    let n = u32::from_le_bytes(bytes[magic.len()..magic.len() + 4].try_into().expect("4")) as usize;
    let start = magic.len() + 4;
    if bytes.len() < start + n {
        return Err(bad(
            path,
            format!("truncated: the header alone needs {} bytes", start + n),
        ));
    }
    let header: serde_json::Value = serde_json::from_slice(&bytes[start..start + n])
        .map_err(|e| bad(path, format!("unreadable header: {e}")))?;
    // The format number first, so that a newer layout is named as such.
    let found = header.get("format").and_then(|f| f.as_u64()).unwrap_or(0);
    if found != format as u64 {
        return Err(bad(
            path,
            format!("{what} file format {found}; this build reads format {format}"),
        ));
    }
    let list: Vec<Section> = header
        .get("sections")
        .cloned()
        .map(serde_json::from_value)
        .transpose()
        .map_err(|e| bad(path, format!("unreadable header: {e}")))?
        .unwrap_or_default();
    let need: u64 = list.iter().map(|s| s.bytes).sum::<u64>() + (start + n) as u64;
    if (bytes.len() as u64) < need {
        return Err(bad(
            path,
            format!("truncated: {} bytes of {need}", bytes.len()),
        ));
    }
    let mut at = start + n;
    let mut sections = Vec::with_capacity(list.len());
    for s in &list {
        let b = &bytes[at..at + s.bytes as usize];
        at += s.bytes as usize;
        if hex(b) != s.sha256 {
            return Err(bad(
                path,
                format!("section `{}` is corrupt (sha256 mismatch)", s.name),
            ));
        }
        sections.push((s.name.clone(), b.to_vec()));
    }
    Ok(Contents { header, sections })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_refusals() {
        let dir = std::env::temp_dir().join(format!("clayform-container-{}", std::process::id()));
        let p = dir.join("m.bin");
        write(
            &p,
            b"test\n",
            3,
            serde_json::json!({"k": 1}),
            &[("a", b"xyz"), ("b", b"")],
        )
        .unwrap();
        let c = read(&p, b"test\n", 3, "test").unwrap();
        assert_eq!(c.header["k"], 1);
        assert_eq!(c.section("a"), Some(&b"xyz"[..]));
        assert_eq!(c.section("b"), Some(&b""[..]));
        let e = read(&p, b"other\n", 3, "other model")
            .unwrap_err()
            .to_string();
        assert!(e.ends_with("not a other model file"), "{e}");
        let e = read(&p, b"test\n", 4, "test").unwrap_err().to_string();
        assert!(
            e.contains("test file format 3; this build reads format 4"),
            "{e}"
        );
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 1]).unwrap();
        let e = read(&p, b"test\n", 3, "test").unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
        let mut bytes = bytes;
        let last = bytes.len() - 2;
        bytes[last] ^= 1;
        std::fs::write(&p, &bytes).unwrap();
        let e = read(&p, b"test\n", 3, "test").unwrap_err().to_string();
        assert!(e.contains("section `a` is corrupt"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
