//! Serde for `faer::Mat<T>`: `{"rows": r, "cols": c, "data": [row-major values]}`, as the
//! model files hold matrices.

use faer::Mat;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

#[derive(Serialize, Deserialize)]
struct Dense<T> {
    rows: usize,
    cols: usize,
    data: Vec<T>,
}

/// Writes a matrix as `{rows, cols, data}` (row-major).
pub fn serialize<T: Copy + Serialize, S: Serializer>(m: &Mat<T>, s: S) -> Result<S::Ok, S::Error> {
    let mut data = Vec::with_capacity(m.nrows() * m.ncols());
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            data.push(m[(i, j)]);
        }
    }
    Dense {
        rows: m.nrows(),
        cols: m.ncols(),
        data,
    }
    .serialize(s)
}

/// Reads a matrix written by [`serialize`], checking its size.
pub fn deserialize<'de, T: Copy + Deserialize<'de>, D: Deserializer<'de>>(
    d: D,
) -> Result<Mat<T>, D::Error> {
    let dense = Dense::<T>::deserialize(d)?;
    if dense.rows.checked_mul(dense.cols) != Some(dense.data.len()) {
        return Err(serde::de::Error::custom(format!(
            "matrix of {}x{} has {} values",
            dense.rows,
            dense.cols,
            dense.data.len()
        )));
    }
    Ok(Mat::from_fn(dense.rows, dense.cols, |i, j| {
        dense.data[i * dense.cols + j]
    }))
}
