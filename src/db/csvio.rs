//! Reading CSV tables with exact headers, reporting `file:line: field: problem`.

#![forbid(unsafe_code)]

use std::path::Path;

use serde::de::DeserializeOwned;

use crate::error::DataError;

/// Parse `text` (the contents of `path`) as a CSV table whose header is exactly
/// `expected`, deserializing every data row into `T`. Returns each row with its
/// 1-based line number.
pub(crate) fn read_table<T: DeserializeOwned>(
    path: &Path,
    text: &str,
    expected: &[&str],
) -> Result<Vec<(usize, T)>, DataError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = rdr.headers().map_err(|e| csv_error(path, &e, &[]))?.clone();
    if headers.is_empty() || (headers.len() == 1 && headers[0].is_empty()) {
        return Err(DataError::new(
            path,
            Some(1),
            "header",
            format!("empty file; expected the header `{}`", expected.join(",")),
        ));
    }
    let got: Vec<&str> = headers.iter().collect();
    if got != expected {
        let field = got
            .iter()
            .zip(expected)
            .find(|(g, e)| g != e)
            .map(|(g, _)| g.to_string())
            .unwrap_or_else(|| "header".to_string());
        return Err(DataError::new(
            path,
            Some(1),
            field,
            format!(
                "header is `{}`, expected `{}`",
                got.join(","),
                expected.join(",")
            ),
        ));
    }
    let names: Vec<String> = expected.iter().map(|s| s.to_string()).collect();
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| csv_error(path, &e, &names))?;
        let line = rec.position().map_or(0, |p| p.line() as usize);
        for (i, v) in rec.iter().enumerate() {
            if v.is_empty() && names[i] != "description" {
                return Err(DataError::new(path, Some(line), &names[i], "empty value"));
            }
        }
        let row: T = rec
            .deserialize(Some(&headers))
            .map_err(|e| csv_error(path, &e, &names))?;
        out.push((line, row));
    }
    Ok(out)
}

fn csv_error(path: &Path, e: &csv::Error, names: &[String]) -> DataError {
    let line = e.position().map(|p| p.line() as usize);
    match e.kind() {
        csv::ErrorKind::Deserialize { err, .. } => {
            let field = err
                .field()
                .and_then(|i| names.get(i as usize))
                .cloned()
                .unwrap_or_default();
            DataError::new(path, line, field, err.kind().to_string())
        }
        csv::ErrorKind::UnequalLengths {
            expected_len, len, ..
        } => DataError::new(
            path,
            line,
            "",
            format!("row has {len} fields, the header has {expected_len}"),
        ),
        csv::ErrorKind::Utf8 { .. } => DataError::new(path, line, "", "not valid UTF-8"),
        _ => DataError::new(path, line, "", e.to_string()),
    }
}

/// A number that must be finite and at least zero.
pub(crate) fn non_negative(
    path: &Path,
    line: usize,
    field: &str,
    value: f64,
) -> Result<f64, DataError> {
    if !value.is_finite() {
        return Err(DataError::new(
            path,
            Some(line),
            field,
            format!("{value} is not a finite number"),
        ));
    }
    if value < 0.0 {
        return Err(DataError::new(
            path,
            Some(line),
            field,
            format!("{value} is negative"),
        ));
    }
    Ok(value)
}

/// A name made of lower-case letters, digits and `_`, starting with a letter.
pub(crate) fn check_name(
    path: &Path,
    line: usize,
    field: &str,
    name: &str,
) -> Result<(), DataError> {
    let ok = name.chars().next().is_some_and(|c| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
    if ok {
        Ok(())
    } else {
        Err(DataError::new(
            path,
            Some(line),
            field,
            format!("'{name}' is not a valid name (lower-case letters, digits and '_', starting with a letter)"),
        ))
    }
}
