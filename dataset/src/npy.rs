//! NumPy `.npy` files (format 1.0), written as a stream: the header is rewritten with the
//! final row count when the file is finished, so no array needs to fit in memory.

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::DatasetError;

/// Bytes reserved for the magic, the version, the header length and the header text; the text
/// is padded with spaces to fill it, as the format allows.
const HEADER_BYTES: usize = 128;

/// The element types written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dtype {
    /// Little-endian 32-bit float (`<f4`).
    F32,
    /// Unsigned byte (`|u1`).
    U8,
    /// Little-endian unsigned 32-bit integer (`<u4`): row indices.
    U32,
}

impl Dtype {
    fn descr(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::U8 => "|u1",
            Dtype::U32 => "<u4",
        }
    }

    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Dtype::F32 | Dtype::U32 => 4,
            Dtype::U8 => 1,
        }
    }
}

fn header(dtype: Dtype, rows: usize, row_shape: &[usize]) -> Vec<u8> {
    let mut shape = rows.to_string();
    for d in row_shape {
        shape.push_str(&format!(", {d}"));
    }
    if row_shape.is_empty() {
        shape.push(',');
    }
    let mut text = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': ({shape}), }}",
        dtype.descr()
    );
    // Magic (6) + version (2) + length (2) + text, ending in a newline, 128 bytes in all.
    while text.len() < HEADER_BYTES - 10 - 1 {
        text.push(' ');
    }
    text.push('\n');
    let mut out = Vec::with_capacity(HEADER_BYTES);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(text.len() as u16).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out
}

/// A `.npy` file written row by row: an array of shape `(rows, row_shape...)`.
#[derive(Debug)]
pub struct NpyWriter {
    path: PathBuf,
    file: BufWriter<File>,
    dtype: Dtype,
    row_shape: Vec<usize>,
    row_len: usize,
    rows: usize,
}

impl NpyWriter {
    /// Creates the file (replacing any) with room for the header.
    pub fn create(
        path: &Path,
        dtype: Dtype,
        row_shape: &[usize],
    ) -> Result<NpyWriter, DatasetError> {
        let io = |source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = BufWriter::new(File::create(path).map_err(io)?);
        file.write_all(&header(dtype, 0, row_shape)).map_err(io)?;
        Ok(NpyWriter {
            path: path.to_path_buf(),
            file,
            dtype,
            row_shape: row_shape.to_vec(),
            row_len: row_shape.iter().product(),
            rows: 0,
        })
    }

    fn io(&self, source: std::io::Error) -> DatasetError {
        DatasetError::Io {
            path: self.path.clone(),
            source,
        }
    }

    /// Appends one row of floats.
    ///
    /// # Panics
    /// When the row has the wrong length or the file holds another type.
    #[track_caller]
    pub fn push_f32(&mut self, row: &[f32]) -> Result<(), DatasetError> {
        assert!(
            self.dtype == Dtype::F32 && row.len() == self.row_len,
            "row of the wrong shape or type"
        );
        let mut bytes = Vec::with_capacity(row.len() * 4);
        for v in row {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        self.file.write_all(&bytes).map_err(|e| self.io(e))?;
        self.rows += 1;
        Ok(())
    }

    /// Appends one row of bytes.
    ///
    /// # Panics
    /// When the row has the wrong length or the file holds another type.
    #[track_caller]
    pub fn push_u8(&mut self, row: &[u8]) -> Result<(), DatasetError> {
        assert!(
            self.dtype == Dtype::U8 && row.len() == self.row_len,
            "row of the wrong shape or type"
        );
        self.file.write_all(row).map_err(|e| self.io(e))?;
        self.rows += 1;
        Ok(())
    }

    /// Appends one row of unsigned 32-bit integers.
    ///
    /// # Panics
    /// When the row has the wrong length or the file holds another type.
    #[track_caller]
    pub fn push_u32(&mut self, row: &[u32]) -> Result<(), DatasetError> {
        assert!(
            self.dtype == Dtype::U32 && row.len() == self.row_len,
            "row of the wrong shape or type"
        );
        let bytes: Vec<u8> = row.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.file.write_all(&bytes).map_err(|e| self.io(e))?;
        self.rows += 1;
        Ok(())
    }

    /// Writes the final shape into the header, flushes and syncs the file; returns the rows.
    pub fn finish(self) -> Result<usize, DatasetError> {
        let rows = self.rows;
        let header = header(self.dtype, rows, &self.row_shape);
        let path = self.path.clone();
        let io = |source| DatasetError::Io {
            path: path.clone(),
            source,
        };
        let mut file = self.file.into_inner().map_err(|e| io(e.into_error()))?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        file.write_all(&header).map_err(io)?;
        file.sync_all().map_err(io)?;
        Ok(rows)
    }
}

/// Writes a whole float array at once.
pub fn write_f32(path: &Path, shape: &[usize], values: &[f32]) -> Result<(), DatasetError> {
    let mut writer = NpyWriter::create(path, Dtype::F32, &shape[1..])?;
    for row in values.chunks(shape[1..].iter().product::<usize>().max(1)) {
        writer.push_f32(row)?;
    }
    writer.finish()?;
    Ok(())
}

/// Opens a `.npy` file (format 1.0, the dtypes of [`Dtype`]) and reads its header: (dtype,
/// shape, the reader at the first data byte), for streaming the data.
pub fn open(path: &Path) -> Result<(Dtype, Vec<usize>, std::io::BufReader<File>), DatasetError> {
    let (dtype, shape, reader, _) = open_at_data(path)?;
    Ok((dtype, shape, reader))
}

/// [`open`], with the byte offset of the first value.
fn open_at_data(
    path: &Path,
) -> Result<(Dtype, Vec<usize>, std::io::BufReader<File>, u64), DatasetError> {
    use std::io::Read as _;
    let io = |source| DatasetError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bad = |what: String| io(std::io::Error::new(std::io::ErrorKind::InvalidData, what));
    let mut reader = std::io::BufReader::with_capacity(1 << 20, File::open(path).map_err(io)?);
    let mut start = [0u8; 10];
    reader.read_exact(&mut start).map_err(io)?;
    if &start[..8] != b"\x93NUMPY\x01\x00" {
        return Err(bad("not a version 1.0 .npy file".into()));
    }
    let mut header = vec![0u8; u16::from_le_bytes([start[8], start[9]]) as usize];
    reader.read_exact(&mut header).map_err(io)?;
    let text = String::from_utf8(header).map_err(|_| bad("header is not text".into()))?;
    let (dtype, shape) = parse_header(&text).map_err(bad)?;
    let data_start = 10 + text.len() as u64;
    Ok((dtype, shape, reader, data_start))
}

/// A `.npy` file read one row at a time, at any row: positional reads, so that several
/// threads may read one file at once and nothing but the rows asked for is held in memory.
#[derive(Debug)]
pub struct NpyRows {
    path: PathBuf,
    file: File,
    dtype: Dtype,
    shape: Vec<usize>,
    data_start: u64,
    row_bytes: usize,
}

impl NpyRows {
    /// Opens a file and reads its header.
    pub fn open(path: &Path) -> Result<NpyRows, DatasetError> {
        let (dtype, shape, reader, data_start) = open_at_data(path)?;
        let row_bytes = shape.iter().skip(1).product::<usize>() * dtype.size();
        let file = reader.into_inner();
        let rows = shape.first().copied().unwrap_or(0);
        let needed = data_start + (rows * row_bytes) as u64;
        let length = file
            .metadata()
            .map_err(|source| DatasetError::Io {
                path: path.to_path_buf(),
                source,
            })?
            .len();
        if length < needed {
            return Err(DatasetError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    format!("truncated: {length} bytes, its header says {needed}"),
                ),
            });
        }
        Ok(NpyRows {
            path: path.to_path_buf(),
            file,
            dtype,
            shape,
            data_start,
            row_bytes,
        })
    }

    /// The value type.
    pub fn dtype(&self) -> Dtype {
        self.dtype
    }

    /// The array's shape (rows first).
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// Rows in the file.
    pub fn rows(&self) -> usize {
        self.shape.first().copied().unwrap_or(0)
    }

    /// The raw little-endian bytes of row `row` into `out` (of the row's size).
    ///
    /// # Panics
    /// When `out` is not one row long.
    #[track_caller]
    pub fn read_row(&self, row: usize, out: &mut [u8]) -> Result<(), DatasetError> {
        assert_eq!(out.len(), self.row_bytes, "a buffer of one row");
        let io = |source| DatasetError::Io {
            path: self.path.clone(),
            source,
        };
        if row >= self.rows() {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("row {row} of {}", self.rows()),
            )));
        }
        let at = self.data_start + (row * self.row_bytes) as u64;
        read_exact_at(&self.file, out, at).map_err(io)
    }

    /// Row `row` of a float32 file into `out` (values, not bytes).
    ///
    /// # Panics
    /// When the file is not float32 or `out` is not one row long.
    #[track_caller]
    pub fn read_f32_row(&self, row: usize, out: &mut [f32]) -> Result<(), DatasetError> {
        assert!(self.dtype == Dtype::F32, "a float32 file");
        let mut bytes = vec![0u8; self.row_bytes];
        self.read_row(row, &mut bytes)?;
        for (v, b) in out.iter_mut().zip(bytes.chunks_exact(4)) {
            *v = f32::from_le_bytes(b.try_into().expect("4 bytes"));
        }
        Ok(())
    }
}

#[cfg(unix)]
fn read_exact_at(file: &File, out: &mut [u8], at: u64) -> std::io::Result<()> {
    std::os::unix::fs::FileExt::read_exact_at(file, out, at)
}

#[cfg(windows)]
fn read_exact_at(file: &File, mut out: &mut [u8], mut at: u64) -> std::io::Result<()> {
    while !out.is_empty() {
        match std::os::windows::fs::FileExt::seek_read(file, out, at) {
            Ok(0) => return Err(std::io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => {
                out = &mut out[n..];
                at += n as u64;
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Reads a `.npy` file whole: (dtype, shape, raw little-endian bytes of the data).
pub fn read(path: &Path) -> Result<(Dtype, Vec<usize>, Vec<u8>), DatasetError> {
    use std::io::Read as _;
    let (dtype, shape, mut reader) = open(path)?;
    let mut bytes = Vec::new();
    reader
        .read_to_end(&mut bytes)
        .map_err(|source| DatasetError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    Ok((dtype, shape, bytes))
}

/// The dtype and shape a `.npy` header text names (the dtypes of [`Dtype`] only).
pub fn parse_header(text: &str) -> Result<(Dtype, Vec<usize>), String> {
    let dtype = if text.contains("'<f4'") {
        Dtype::F32
    } else if text.contains("'|u1'") {
        Dtype::U8
    } else if text.contains("'<u4'") {
        Dtype::U32
    } else {
        return Err("unknown dtype (float32, uint8 and uint32 are read)".into());
    };
    if text.contains("'fortran_order': True") {
        return Err("Fortran-ordered arrays are not read".into());
    }
    let shape_text = text
        .split("'shape': (")
        .nth(1)
        .and_then(|rest| rest.split(')').next())
        .ok_or("no shape")?;
    let shape = shape_text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().map_err(|_| "shape is not numbers".to_string()))
        .collect::<Result<_, _>>()?;
    Ok((dtype, shape))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_numpy_format_one() {
        let h = header(Dtype::F32, 12, &[240, 69]);
        assert_eq!(h.len(), HEADER_BYTES);
        assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
        let text = std::str::from_utf8(&h[10..]).unwrap();
        assert!(
            text.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (12, 240, 69), }")
        );
        assert!(text.ends_with('\n'));
        assert!(
            std::str::from_utf8(&header(Dtype::U8, 3, &[])[10..])
                .unwrap()
                .contains("'shape': (3,)")
        );
    }

    #[test]
    fn streams_rows_and_reads_them_back() {
        let dir = std::env::temp_dir().join(format!("mocap-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("x.npy");
        let mut writer = NpyWriter::create(&path, Dtype::F32, &[2, 3]).unwrap();
        writer.push_f32(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        writer.push_f32(&[-1.0; 6]).unwrap();
        assert_eq!(writer.finish().unwrap(), 2);
        let (dtype, shape, data) = read(&path).unwrap();
        assert_eq!((dtype, shape), (Dtype::F32, vec![2, 2, 3]));
        let values: Vec<f32> = data
            .chunks(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
            .collect();
        assert_eq!(values[..6], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(values[6..], [-1.0; 6]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
