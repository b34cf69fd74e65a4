//! Base heights read from a file (MODEL §6, `base.topography.kind = "file"`).

use crate::error::{Error, Result};
use std::path::Path;

/// Reads heights from a CSV: one number per line; a first line without a
/// number in it is taken as a header. A line with several columns (an x, z
/// profile), separated by commas or by spaces, is an error: base sphere j
/// sits at x = j l0 (MODEL §1), so only heights are read, and silently
/// taking x for z (or a first line of numbers for a header) would be wrong.
pub fn read_heights(path: &Path) -> Result<Vec<f64>> {
    // A measured profile of even 10⁷ heights is ~200 MB; anything larger,
    // or not a file at all (/dev/zero, a folder), is refused before reading.
    const MAX_BYTES: u64 = 1 << 30;
    let meta = std::fs::metadata(path).map_err(|e| Error::read(path, e))?;
    if !meta.is_file() || meta.len() > MAX_BYTES {
        return Err(Error::config(
            "base.topography.path",
            path.display(),
            "a CSV file of at most 1 GiB",
            if meta.is_file() {
                format!("the file has {} bytes", meta.len())
            } else {
                "it is not a regular file".to_string()
            },
        ));
    }
    let text = std::fs::read_to_string(path).map_err(|e| Error::read(path, e))?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|f| !f.is_empty())
            .collect();
        let numbers = fields.len();
        if numbers == 0 {
            continue;
        }
        let at = || format!("{}:{}", path.display(), i + 1);
        let parsed: Vec<Option<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
        // A header line (no number in it) is skipped; a first line with a
        // number is data.
        if i == 0 && parsed.iter().all(Option::is_none) {
            continue;
        }
        if numbers > 1 {
            // Two are likely an (x, z) profile; more, heights on one line.
            let why = if numbers > 2 {
                "values; give each height on a line of its own"
            } else {
                "columns (x, z?); base sphere j sits at x = j l0, so the file gives only its height: keep the height column alone"
            };
            return Err(Error::config(
                "base.topography.path",
                at(),
                "one height per line",
                format!(
                    "the line '{}' has {numbers} {why}",
                    crate::error::shorten(line.trim(), 80)
                ),
            ));
        }
        match parsed[0] {
            Some(v) if v.is_finite() => out.push(v),
            _ => {
                return Err(Error::config(
                    "base.topography.path",
                    at(),
                    "one finite number per line",
                    format!(
                        "'{}' is not a height",
                        crate::error::shorten(line.trim(), 80)
                    ),
                ))
            }
        }
    }
    if out.is_empty() {
        return Err(Error::config(
            "base.topography.path",
            path.display(),
            "a CSV with one height per line",
            "no heights found",
        ));
    }
    Ok(out)
}
