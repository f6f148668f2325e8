//! Precomputed pooled descriptors (`dataset.descriptors = { wks = "a.csv", ... }`): CSV files
//! without header, one row per shape in model-id order of the `.cla` (row i = the i-th smallest
//! model id), comma-separated numbers. A pipeline that starts here skips the per-shape chain.
use crate::linalg::Matrix;
use std::path::Path;

/// Parses the CSV text of one descriptor file. `origin` names the file in errors, which give
/// the 1-based line (and column) at fault: a ragged row, a value that is not a finite number,
/// an empty line before the last row, or no rows at all.
pub fn parse_csv(text: &str, origin: &str) -> Result<Matrix, String> {
    let text = text.strip_prefix('\u{FEFF}').unwrap_or(text);
    let lines: Vec<&str> = text.lines().collect();
    // Trailing blank lines are tolerated; a blank line between rows would shift every row
    // after it to the wrong shape, so it is an error.
    let last = lines.iter().rposition(|l| !l.trim().is_empty());
    let Some(last) = last else {
        return Err(format!("{origin}: no rows (expected one row per shape)"));
    };
    let mut cols = 0usize;
    let mut data = Vec::new();
    for (i, line) in lines[..=last].iter().enumerate() {
        let n = i + 1;
        if line.trim().is_empty() {
            return Err(format!(
                "{origin}: line {n} is empty (one row per shape, no blank lines)"
            ));
        }
        let before = data.len();
        for (c, field) in line.split(',').enumerate() {
            let f = field.trim();
            match f.parse::<f64>() {
                Ok(v) if v.is_finite() => data.push(v),
                Ok(_) => {
                    return Err(format!(
                        "{origin}: line {n}, column {}: `{f}` is not a finite number",
                        c + 1
                    ))
                }
                Err(_) => {
                    return Err(format!(
                        "{origin}: line {n}, column {}: `{}` is not a number",
                        c + 1,
                        clip(f)
                    ))
                }
            }
        }
        let got = data.len() - before;
        if i == 0 {
            cols = got;
        } else if got != cols {
            return Err(format!(
                "{origin}: line {n} has {got} values, line 1 has {cols} (ragged rows)"
            ));
        }
    }
    Ok(Matrix {
        rows: last + 1,
        cols,
        data,
    })
}

fn clip(s: &str) -> String {
    if s.chars().count() > 24 {
        format!("{}…", s.chars().take(24).collect::<String>())
    } else {
        s.to_string()
    }
}

/// Reads and parses `path`, checking that it has one row per labelled model (`labels` names
/// the `.cla` in the error).
pub fn read_descriptors(path: &Path, rows: usize, labels: &Path) -> Result<Matrix, String> {
    let origin = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| format!("{origin}: cannot read: {e}"))?;
    parse_bytes(&bytes, &origin, rows, &labels.display().to_string())
}

/// [`parse_csv`] on raw bytes plus the row-count check.
pub fn parse_bytes(
    bytes: &[u8],
    origin: &str,
    rows: usize,
    labels: &str,
) -> Result<Matrix, String> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| format!("{origin}: not UTF-8 text (byte {})", e.valid_up_to()))?;
    let m = parse_csv(text, origin)?;
    if m.rows != rows {
        return Err(format!(
            "{origin}: {} rows, but {labels} labels {rows} models (one row per model, in model-id order)",
            m.rows
        ));
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_rows_in_order() {
        let m = parse_csv("1, 2.5,-3\n4e-1,5,6\r\n\n\n", "a.csv").unwrap();
        assert_eq!((m.rows, m.cols), (2, 3));
        assert_eq!(m.data, vec![1.0, 2.5, -3.0, 0.4, 5.0, 6.0]);
        let m = parse_csv("\u{FEFF}7\n8", "a.csv").unwrap();
        assert_eq!(m.data, vec![7.0, 8.0]);
    }

    #[test]
    fn errors_name_file_line_and_problem() {
        let e = parse_csv("1,2\n3,4\n5\n", "a.csv").unwrap_err();
        assert_eq!(e, "a.csv: line 3 has 1 values, line 1 has 2 (ragged rows)");
        let e = parse_csv("1,2\n3,x4\n", "a.csv").unwrap_err();
        assert_eq!(e, "a.csv: line 2, column 2: `x4` is not a number");
        let e = parse_csv("1,2\n3,\n", "a.csv").unwrap_err();
        assert_eq!(e, "a.csv: line 2, column 2: `` is not a number");
        let e = parse_csv("1,NaN\n", "a.csv").unwrap_err();
        assert_eq!(e, "a.csv: line 1, column 2: `NaN` is not a finite number");
        let e = parse_csv("1\n\n2\n", "a.csv").unwrap_err();
        assert!(e.starts_with("a.csv: line 2 is empty"), "{e}");
        let e = parse_csv(" \n\n", "a.csv").unwrap_err();
        assert!(e.starts_with("a.csv: no rows"), "{e}");
        let e = parse_bytes(b"1\n2\n", "a.csv", 3, "x.cla").unwrap_err();
        assert!(
            e.starts_with("a.csv: 2 rows, but x.cla labels 3 models"),
            "{e}"
        );
        assert!(!e.contains('\n'));
        let e = parse_bytes(&[0xff, 0x31], "a.csv", 1, "x.cla").unwrap_err();
        assert!(e.contains("not UTF-8"), "{e}");
    }
}
