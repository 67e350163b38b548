//! Exact binary snapshots of a run's state for `vec-train --resume` (docs/design.md §S).
//!
//! Every value is written as its bits (floats included), little-endian, so a resumed run
//! continues with exactly the numbers it stopped with. A reader never trusts the file: lengths
//! are checked against the bytes left before anything is allocated, booleans must be 0 or 1,
//! and each section starts with its name so a mismatch says where the file went wrong.

use thiserror::Error;

/// Why a snapshot could not be read.
#[derive(Debug, Error, PartialEq)]
pub enum SnapshotError {
    #[error("the state file ends early (in {0})")]
    Truncated(String),
    #[error("the state file is damaged: {0}")]
    Invalid(String),
}

/// Appends values to a byte buffer.
#[derive(Default)]
pub struct Writer {
    pub buf: Vec<u8>,
}

impl Writer {
    /// Start a named section (checked by [`Reader::section`]).
    pub fn section(&mut self, name: &str) {
        name.to_string().save(self);
    }
    pub fn put<T: Snapshot>(&mut self, v: &T) {
        v.save(self);
    }
    /// A slice, in the form of a `Vec<T>` (read back with [`Reader::get`] or [`Reader::fill`]).
    pub fn put_slice<T: Snapshot>(&mut self, v: &[T]) {
        v.len().save(self);
        for x in v {
            x.save(self);
        }
    }
    fn bytes(&mut self, b: &[u8]) {
        self.buf.extend_from_slice(b);
    }
}

/// Reads values back from a byte slice.
pub struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    /// The section being read (named in errors).
    at: String,
}

impl<'a> Reader<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self {
            data,
            pos: 0,
            at: "the header".into(),
        }
    }

    /// Expect the section `name` next.
    pub fn section(&mut self, name: &str) -> Result<(), SnapshotError> {
        let got = String::load(self)?;
        if got != name {
            return Err(SnapshotError::Invalid(format!(
                "expected section `{name}` after {}, found {:?}",
                self.at,
                got.chars().take(40).collect::<String>()
            )));
        }
        self.at = format!("section `{name}`");
        Ok(())
    }

    /// Read the next section's name, whatever it is (a caller that knows several).
    pub fn any_section(&mut self) -> Result<String, SnapshotError> {
        let got = String::load(self)?;
        // Debug-quoted: a damaged name may hold line breaks, and errors are one line.
        self.at = format!("section {:?}", got.chars().take(40).collect::<String>());
        Ok(got)
    }

    pub fn get<T: Snapshot>(&mut self) -> Result<T, SnapshotError> {
        T::load(self)
    }

    /// Fill `dst` from a saved vector of the same length (the length names the field).
    pub fn fill<T: Snapshot>(&mut self, dst: &mut [T], what: &str) -> Result<(), SnapshotError> {
        let n = self.len(1)?;
        if n != dst.len() {
            return Err(self.invalid(format!("{what} holds {n} values, expected {}", dst.len())));
        }
        for d in dst.iter_mut() {
            *d = T::load(self)?;
        }
        Ok(())
    }

    /// Whether every byte has been read.
    pub fn finish(&self) -> Result<(), SnapshotError> {
        if self.pos == self.data.len() {
            Ok(())
        } else {
            Err(SnapshotError::Invalid(format!(
                "{} unread bytes after {}",
                self.data.len() - self.pos,
                self.at
            )))
        }
    }

    pub fn invalid(&self, what: String) -> SnapshotError {
        SnapshotError::Invalid(format!("{what} (in {})", self.at))
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], SnapshotError> {
        if self.data.len() - self.pos < n {
            return Err(SnapshotError::Truncated(self.at.clone()));
        }
        let b = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(b)
    }

    /// A length prefix, refused when `elem` bytes per element cannot fit in what is left.
    fn len(&mut self, elem: usize) -> Result<usize, SnapshotError> {
        let n = u64::load(self)?;
        let left = (self.data.len() - self.pos) as u64;
        if n.saturating_mul(elem as u64) > left {
            return Err(SnapshotError::Truncated(self.at.clone()));
        }
        Ok(n as usize)
    }
}

/// A value with an exact binary form.
pub trait Snapshot: Sized {
    fn save(&self, w: &mut Writer);
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError>;
}

macro_rules! snapshot_le {
    ($($t:ty),*) => {$(
        impl Snapshot for $t {
            fn save(&self, w: &mut Writer) {
                w.bytes(&self.to_le_bytes());
            }
            fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
                let b = r.take(std::mem::size_of::<$t>())?;
                Ok(<$t>::from_le_bytes(b.try_into().expect("take returned the size asked")))
            }
        }
    )*};
}
snapshot_le!(u8, u32, u64, i32, f32, f64);

impl Snapshot for usize {
    fn save(&self, w: &mut Writer) {
        (*self as u64).save(w);
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        let v = u64::load(r)?;
        usize::try_from(v).map_err(|_| r.invalid(format!("{v} does not fit this machine's usize")))
    }
}

impl Snapshot for bool {
    fn save(&self, w: &mut Writer) {
        (*self as u8).save(w);
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        match u8::load(r)? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(r.invalid(format!("boolean byte {b}"))),
        }
    }
}

impl<T: Snapshot> Snapshot for Option<T> {
    fn save(&self, w: &mut Writer) {
        self.is_some().save(w);
        if let Some(v) = self {
            v.save(w);
        }
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        Ok(if bool::load(r)? {
            Some(T::load(r)?)
        } else {
            None
        })
    }
}

impl<A: Snapshot, B: Snapshot> Snapshot for (A, B) {
    fn save(&self, w: &mut Writer) {
        self.0.save(w);
        self.1.save(w);
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        Ok((A::load(r)?, B::load(r)?))
    }
}

impl<A: Snapshot, B: Snapshot, C: Snapshot> Snapshot for (A, B, C) {
    fn save(&self, w: &mut Writer) {
        self.0.save(w);
        self.1.save(w);
        self.2.save(w);
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        Ok((A::load(r)?, B::load(r)?, C::load(r)?))
    }
}

impl<T: Snapshot, const N: usize> Snapshot for [T; N] {
    fn save(&self, w: &mut Writer) {
        for v in self {
            v.save(w);
        }
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        let mut v = Vec::with_capacity(N);
        for _ in 0..N {
            v.push(T::load(r)?);
        }
        Ok(v.try_into()
            .unwrap_or_else(|_| unreachable!("N values were read")))
    }
}

impl<T: Snapshot> Snapshot for Vec<T> {
    fn save(&self, w: &mut Writer) {
        w.put_slice(self);
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        // At least one byte per element is left in the file; memory grows as values arrive.
        let n = r.len(1)?;
        let mut v = Vec::with_capacity(n.min(1 << 16));
        for _ in 0..n {
            v.push(T::load(r)?);
        }
        Ok(v)
    }
}

impl Snapshot for String {
    fn save(&self, w: &mut Writer) {
        self.len().save(w);
        w.bytes(self.as_bytes());
    }
    fn load(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        let n = r.len(1)?;
        let b = r.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| r.invalid("text that is not UTF-8".into()))
    }
}

/// `Snapshot` for a struct, field by field in the order listed (every field must be listed).
#[macro_export]
macro_rules! snapshot_struct {
    ($t:ty { $($f:ident),* $(,)? }) => {
        impl $crate::snapshot::Snapshot for $t {
            fn save(&self, w: &mut $crate::snapshot::Writer) {
                $( $crate::snapshot::Snapshot::save(&self.$f, w); )*
            }
            fn load(
                r: &mut $crate::snapshot::Reader<'_>,
            ) -> Result<Self, $crate::snapshot::SnapshotError> {
                Ok(Self { $( $f: $crate::snapshot::Snapshot::load(r)?, )* })
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_bit_exactly() {
        let mut w = Writer::default();
        w.section("a");
        w.put(&vec![1.5f32, f32::NAN, -0.0, f32::MIN_POSITIVE / 2.0]);
        w.put(&Some((7u32, -3i32)));
        w.put(&[true, false]);
        w.put(&f64::from_bits(0x7ff8_dead_beef_0001));
        w.put(&"héllo".to_string());
        let mut r = Reader::new(&w.buf);
        r.section("a").unwrap();
        let v: Vec<f32> = r.get().unwrap();
        assert_eq!(v[0], 1.5);
        assert!(v[1].is_nan());
        assert_eq!(v[2].to_bits(), (-0.0f32).to_bits());
        assert_eq!(v[3], f32::MIN_POSITIVE / 2.0);
        assert_eq!(r.get::<Option<(u32, i32)>>().unwrap(), Some((7, -3)));
        assert_eq!(r.get::<[bool; 2]>().unwrap(), [true, false]);
        assert_eq!(r.get::<f64>().unwrap().to_bits(), 0x7ff8_dead_beef_0001);
        assert_eq!(r.get::<String>().unwrap(), "héllo");
        r.finish().unwrap();
    }

    #[test]
    fn damaged_input_is_an_error_not_a_panic_or_a_huge_allocation() {
        let mut w = Writer::default();
        w.section("s");
        w.put(&u64::MAX); // a length no file can back
        let mut r = Reader::new(&w.buf);
        r.section("s").unwrap();
        assert!(matches!(
            r.get::<Vec<f32>>(),
            Err(SnapshotError::Truncated(_))
        ));
        let mut r = Reader::new(&[2u8]);
        assert!(r.get::<bool>().is_err());
        let mut w = Writer::default();
        w.section("x");
        let mut r = Reader::new(&w.buf);
        assert!(r.section("y").unwrap_err().to_string().contains("`y`"));
        let mut dst = [0f32; 3];
        let mut w = Writer::default();
        w.put(&vec![1f32, 2.0]);
        let mut r = Reader::new(&w.buf);
        assert!(r
            .fill(&mut dst, "obs")
            .unwrap_err()
            .to_string()
            .contains("obs holds 2"));
    }
}
