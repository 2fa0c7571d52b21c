//! Labelled feature tables from CSV: one sample per row, features then the label in the last
//! column (`0`/`1` or `-1`/`1`). A first row that is not all numbers is a header.

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::error::{LearnError, Result};

/// How labels were written, so predictions can be printed the same way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LabelCoding {
    /// `0` negative, `1` positive.
    ZeroOne,
    /// `-1` negative, `1` positive.
    MinusOneOne,
}

impl LabelCoding {
    /// How `positive` is written in this coding.
    pub fn write(&self, positive: bool) -> &'static str {
        match (self, positive) {
            (_, true) => "1",
            (LabelCoding::ZeroOne, false) => "0",
            (LabelCoding::MinusOneOne, false) => "-1",
        }
    }
}

/// A feature table, with labels when the file has them.
#[derive(Clone, Debug)]
pub struct Table {
    /// Features, one row per sample.
    pub x: Mat<f64>,
    /// Labels, when the file has a label column.
    pub y: Option<Vec<bool>>,
    /// How the labels were written.
    pub coding: Option<LabelCoding>,
    /// Column names, when the file has a header.
    pub header: Option<Vec<String>>,
}

/// Why a CSV could not be read: the 1-based line and column, and the problem.
fn csv_err(line: u64, column: Option<usize>, problem: impl Into<String>) -> LearnError {
    LearnError::Csv {
        line,
        column,
        problem: problem.into(),
    }
}

/// Parses a table. `n_features`: `None` for training (last column is the label); `Some(d)`
/// for prediction, where a row has `d` features and optionally a label after them.
pub fn parse_csv(text: &str, n_features: Option<usize>) -> Result<Table> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let mut rows: Vec<(u64, Vec<f64>)> = Vec::new();
    let mut header = None;
    let mut width = None;
    for (k, rec) in reader.records().enumerate() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(k as u64 + 1, |p| p.line());
            csv_err(line, None, format!("not CSV: {e}"))
        })?;
        let line = rec.position().map_or(k as u64 + 1, |p| p.line());
        if rec.iter().all(str::is_empty) {
            continue;
        }
        let parsed: Vec<std::result::Result<f64, usize>> = rec
            .iter()
            .enumerate()
            .map(|(c, s)| s.parse::<f64>().map_err(|_| c))
            .collect();
        if rows.is_empty() && header.is_none() && parsed.iter().any(|r| r.is_err()) {
            header = Some(rec.iter().map(str::to_string).collect::<Vec<_>>());
            width = Some(rec.len());
            continue;
        }
        let w = *width.get_or_insert(rec.len());
        if rec.len() != w {
            return Err(csv_err(
                line,
                None,
                format!("has {} columns; the first row has {w}", rec.len()),
            ));
        }
        let mut values = Vec::with_capacity(w);
        for (c, r) in parsed.into_iter().enumerate() {
            match r {
                Ok(v) if v.is_finite() => values.push(v),
                Ok(v) => {
                    return Err(csv_err(
                        line,
                        Some(c),
                        format!("{v} is not a finite number"),
                    ))
                }
                Err(c) => {
                    let s = rec.get(c).unwrap_or_default();
                    return Err(csv_err(line, Some(c), format!("{s:?} is not a number")));
                }
            }
        }
        rows.push((line, values));
    }
    let Some(w) = width.filter(|_| !rows.is_empty()) else {
        return Err(LearnError::NoRows);
    };
    let (d, has_label) = match n_features {
        None => {
            if w < 2 {
                return Err(LearnError::Columns {
                    columns: w,
                    features: None,
                });
            }
            (w - 1, true)
        }
        Some(d) if w == d => (d, false),
        Some(d) if w == d + 1 => (d, true),
        Some(d) => {
            return Err(LearnError::Columns {
                columns: w,
                features: Some(d),
            })
        }
    };
    let x = Mat::from_fn(rows.len(), d, |i, j| rows[i].1[j]);
    let (y, coding) = if has_label {
        let mut seen_zero = false;
        let mut seen_minus = false;
        let mut y = Vec::with_capacity(rows.len());
        for (line, r) in &rows {
            let l = r[d];
            match l {
                1.0 => y.push(true),
                0.0 => {
                    seen_zero = true;
                    y.push(false)
                }
                -1.0 => {
                    seen_minus = true;
                    y.push(false)
                }
                v => {
                    return Err(csv_err(
                        *line,
                        Some(d),
                        format!("label {v} is not 0, 1 or -1"),
                    ))
                }
            }
        }
        if seen_zero && seen_minus {
            return Err(LearnError::MixedLabels);
        }
        (
            Some(y),
            Some(if seen_minus {
                LabelCoding::MinusOneOne
            } else {
                LabelCoding::ZeroOne
            }),
        )
    } else {
        (None, None)
    };
    Ok(Table {
        x,
        y,
        coding,
        header,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_with_and_without_header() {
        let t = parse_csv("a,b,label\n1,2,1\n3,4.5,0\n", None).unwrap();
        assert_eq!(t.x[(1, 1)], 4.5);
        assert_eq!(t.y.unwrap(), vec![true, false]);
        assert_eq!(t.coding, Some(LabelCoding::ZeroOne));
        assert_eq!(t.header.unwrap()[2], "label");
        let t = parse_csv("1,2,-1\n3,4,1\n\n", None).unwrap();
        assert_eq!(t.coding, Some(LabelCoding::MinusOneOne));
        let p = parse_csv("1,2\n3,4\n", Some(2)).unwrap();
        assert!(p.y.is_none());
    }

    fn err(text: &str) -> String {
        parse_csv(text, None).unwrap_err().to_string()
    }

    #[test]
    fn clear_errors() {
        assert_eq!(
            err("1,2,1\n3,1\n"),
            "data: line 2: has 2 columns; the first row has 3"
        );
        assert_eq!(
            err("1,2,1\n3,x,0\n"),
            "data: line 2, column 2: \"x\" is not a number"
        );
        assert_eq!(
            err("1,2,1\n3,NaN,0\n"),
            "data: line 2, column 2: NaN is not a finite number"
        );
        assert_eq!(
            err("1,2,1\n3,4,2\n"),
            "data: line 2, column 3: label 2 is not 0, 1 or -1"
        );
        assert!(err("1,2,0\n3,4,-1\n").contains("mix 0 and -1"));
        assert_eq!(err("h1,h2\n"), "data: no data rows");
        assert!(parse_csv("1,2,3,4\n", Some(2))
            .unwrap_err()
            .to_string()
            .contains("expects 2 features"));
    }
}
