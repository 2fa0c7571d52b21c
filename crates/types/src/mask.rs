use crate::bbox::BBox;
use crate::error::{Result, TypesError};

/// A binary segmentation mask, row-major, one byte per pixel (`0` = background, `1` = object).
#[derive(Clone, PartialEq, Eq)]
pub struct Mask {
    width: u32,
    height: u32,
    bits: Vec<u8>,
}

impl std::fmt::Debug for Mask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Mask({}x{}, area {})",
            self.width,
            self.height,
            self.area()
        )
    }
}

impl Mask {
    /// An empty mask.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            bits: vec![0; width as usize * height as usize],
        }
    }

    /// From bytes where any non-zero value is foreground.
    pub fn from_raw(width: u32, height: u32, data: &[u8]) -> Result<Self> {
        let expected = width as usize * height as usize;
        if data.len() != expected {
            return Err(TypesError::BufferSize {
                what: "mask",
                width,
                height,
                expected,
                actual: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            bits: data.iter().map(|&b| u8::from(b != 0)).collect(),
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// One byte per pixel, `0` or `1`.
    pub fn as_raw(&self) -> &[u8] {
        &self.bits
    }

    /// Whether pixel `(x, y)` is set (false outside the mask).
    pub fn get(&self, x: u32, y: u32) -> bool {
        x < self.width && y < self.height && self.bits[self.index(x, y)] != 0
    }

    /// Sets a pixel; outside the mask it does nothing and returns false.
    pub fn set(&mut self, x: u32, y: u32, on: bool) -> bool {
        if x >= self.width || y >= self.height {
            return false;
        }
        let i = self.index(x, y);
        self.bits[i] = u8::from(on);
        true
    }

    /// Number of foreground pixels.
    pub fn area(&self) -> usize {
        self.bits.iter().filter(|&&b| b != 0).count()
    }

    /// The tightest box holding every foreground pixel (`x1 = last column + 1`), or `None`
    /// for an empty mask.
    pub fn bbox(&self) -> Option<BBox> {
        let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0u32, 0u32);
        for y in 0..self.height {
            let row = &self.bits[self.index(0, y)..self.index(0, y) + self.width as usize];
            if let (Some(first), Some(last)) = (
                row.iter().position(|&b| b != 0),
                row.iter().rposition(|&b| b != 0),
            ) {
                x0 = x0.min(first as u32);
                x1 = x1.max(last as u32 + 1);
                y0 = y0.min(y);
                y1 = y + 1;
            }
        }
        (x0 != u32::MAX).then(|| BBox {
            x0: f64::from(x0),
            y0: f64::from(y0),
            x1: f64::from(x1),
            y1: f64::from(y1),
        })
    }

    fn index(&self, x: u32, y: u32) -> usize {
        y as usize * self.width as usize + x as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bbox_of_pixels() {
        let mut m = Mask::new(10, 8);
        assert_eq!(m.bbox(), None);
        m.set(2, 3, true);
        m.set(6, 5, true);
        assert!(!m.set(10, 0, true));
        assert_eq!(m.area(), 2);
        assert_eq!(m.bbox(), Some(BBox::new(2.0, 3.0, 7.0, 6.0).unwrap()));
    }

    #[test]
    fn from_raw_checks_size() {
        assert!(Mask::from_raw(2, 2, &[0, 3, 0]).is_err());
        let m = Mask::from_raw(2, 2, &[0, 3, 0, 255]).unwrap();
        assert_eq!(m.as_raw(), &[0, 1, 0, 1]);
    }
}
