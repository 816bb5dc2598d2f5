//! A results table on disk: `results.csv`, `results.parquet` (typed columns: INT64, DOUBLE, BOOLEAN,
//! UTF-8 strings; missing values null) and `results.schema.json` (each column's type, unit and
//! meaning), all from the one column table of [`super::results`]. The Parquet file carries the schema
//! and the units as file key-value metadata (`mrasweep.schema`, `mrasweep.units`): Parquet itself has
//! no per-field metadata without Arrow's embedded schema, which needs the `arrow` feature (heavy).
//!
//! [`ResultsWriter`] streams: a run appends each batch's rows to `results.csv.part` (synced before
//! the manifest counts them) and its typed cells to `results.parquet.part` (a row group each
//! [`ROW_GROUP`] rows); [`ResultsWriter::finish`] closes the Parquet footer and renames both. Memory
//! holds one row group's typed columns, whatever the study's size.

use super::results::{Cell, ColType, Column, Table, schema_json};
use crate::io::write_atomic;
use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Rows per Parquet row group.
const ROW_GROUP: usize = 65_536;

/// The files a run writes into while it is not complete.
pub const CSV_PART: &str = "results.csv.part";
pub const PARQUET_PART: &str = "results.parquet.part";

/// Why the results tables could not be written (or a resumed part read back).
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file of the folder.
    #[error("{}: {source}", path.display())]
    File { path: PathBuf, source: std::io::Error },
    /// A part renamed into place.
    #[error("{} → {to}: {source}", from.display())]
    Rename { from: PathBuf, to: &'static str, source: std::io::Error },
    /// The Parquet writer.
    #[error(transparent)]
    Parquet(#[from] parquet::errors::ParquetError),
    /// Content that does not fit the table: a resumed part cut short or of another study, a row or
    /// cell of a resumed part or a merged shard.
    #[error("{0}")]
    Content(String),
}

/// The error of an I/O call on the file at `path`.
fn file_err(path: &Path) -> impl Fn(std::io::Error) -> DatasetError + '_ {
    move |source| DatasetError::File { path: path.to_path_buf(), source }
}

/// One column's values of the row group being gathered, with Parquet's definition levels (0: null).
enum Buffer {
    Int(Vec<i64>),
    Float(Vec<f64>),
    Bool(Vec<bool>),
    Text(Vec<ByteArray>),
}

struct ColumnBuffer {
    values: Buffer,
    def: Vec<i16>,
}

impl ColumnBuffer {
    fn new(ty: ColType) -> Self {
        let values = match ty {
            ColType::Int => Buffer::Int(Vec::new()),
            ColType::Float => Buffer::Float(Vec::new()),
            ColType::Bool => Buffer::Bool(Vec::new()),
            ColType::Text => Buffer::Text(Vec::new()),
        };
        Self { values, def: Vec::new() }
    }

    /// A cell as its CSV text reads back: an empty cell is null, whatever the column's type.
    fn push_text(&mut self, name: &str, c: &str) -> Result<(), DatasetError> {
        if c.is_empty() {
            self.def.push(0);
            return Ok(());
        }
        let bad = |ty: &str| DatasetError::Content(format!("column {name}: `{c}` is not {ty}"));
        match &mut self.values {
            Buffer::Int(v) => v.push(c.parse().map_err(|_| bad("an integer"))?),
            Buffer::Float(v) => v.push(c.parse().map_err(|_| bad("a number"))?),
            Buffer::Bool(v) => v.push(match c {
                "1" | "true" => true,
                "0" | "false" => false,
                _ => return Err(bad("0 or 1")),
            }),
            Buffer::Text(v) => v.push(ByteArray::from(c)),
        }
        self.def.push(1);
        Ok(())
    }

    /// A typed cell, taking the value its CSV text would read back as.
    fn push_cell(&mut self, name: &str, cell: &Cell) -> Result<(), DatasetError> {
        match (&mut self.values, cell) {
            (Buffer::Float(v), Cell::Float(x)) if !x.is_nan() => v.push(*x),
            (Buffer::Float(_), Cell::Float(_)) => {
                self.def.push(0);
                return Ok(());
            }
            (Buffer::Int(v), Cell::Int(i)) => v.push(*i),
            (Buffer::Bool(v), Cell::Bool(b)) => v.push(*b),
            (Buffer::Text(v), Cell::Text(t)) if !t.is_empty() => v.push(ByteArray::from(t.as_str())),
            _ => return self.push_text(name, &cell.csv()),
        }
        self.def.push(1);
        Ok(())
    }

    fn write(&mut self, col: &mut parquet::file::writer::SerializedColumnWriter<'_>) -> Result<(), DatasetError> {
        let def = Some(self.def.as_slice());
        match &mut self.values {
            Buffer::Int(v) => col.typed::<Int64Type>().write_batch(v, def, None).map(|_| v.clear()),
            Buffer::Float(v) => col.typed::<DoubleType>().write_batch(v, def, None).map(|_| v.clear()),
            Buffer::Bool(v) => col.typed::<BoolType>().write_batch(v, def, None).map(|_| v.clear()),
            Buffer::Text(v) => col.typed::<ByteArrayType>().write_batch(v, def, None).map(|_| v.clear()),
        }?;
        self.def.clear();
        Ok(())
    }
}

/// Writes a results table as it comes: CSV text appended, Parquet row groups from typed cells.
pub struct ResultsWriter {
    out: PathBuf,
    columns: Vec<Column>,
    csv: BufWriter<File>,
    csv_bytes: u64,
    parquet: SerializedFileWriter<File>,
    buffers: Vec<ColumnBuffer>,
    buffered: usize,
    /// One row's CSV record and one cell's text, reused.
    line: Vec<u8>,
    cell: String,
}

impl ResultsWriter {
    /// Starts the tables in `out` (any earlier parts are replaced); the CSV part holds the header.
    pub fn create(out: &Path, columns: Vec<Column>, header: &str) -> Result<Self, DatasetError> {
        let p = out.join(CSV_PART);
        let file = File::create(&p).map_err(file_err(&p))?;
        let mut w = Self::open(out, columns, file, 0)?;
        w.csv_line(header)?;
        Ok(w)
    }

    /// Continues the tables of an interrupted run: the CSV part is cut back to `csv_bytes` (the rows
    /// its manifest counts) and the Parquet part, which has no footer after an interruption, is
    /// rebuilt from those rows.
    pub fn resume(out: &Path, columns: Vec<Column>, header: &str, csv_bytes: u64) -> Result<Self, DatasetError> {
        let p = out.join(CSV_PART);
        let err = file_err(&p);
        let mut file = std::fs::OpenOptions::new().read(true).write(true).open(&p).map_err(&err)?;
        let len = file.metadata().map_err(&err)?.len();
        if len < csv_bytes {
            return Err(DatasetError::Content(format!(
                "{}: {len} bytes, fewer than the {csv_bytes} its manifest counts: the folder is damaged; choose another --out",
                p.display()
            )));
        }
        file.set_len(csv_bytes).map_err(&err)?;
        // the kept rows, read back a row at a time (the part may hold gigabytes)
        let mut kept = std::io::BufReader::with_capacity(1 << 20, File::open(&p).map_err(&err)?);
        let mut first = String::new();
        std::io::BufRead::read_line(&mut kept, &mut first).map_err(&err)?;
        if first.strip_suffix('\n') != Some(header) {
            return Err(DatasetError::Content(format!("{} has another header: the folder mixes studies", p.display())));
        }
        file.seek(std::io::SeekFrom::End(0)).map_err(&err)?;
        let mut w = Self::open(out, columns, file, csv_bytes)?;
        let mut r = csv::ReaderBuilder::new().has_headers(false).from_reader(kept);
        let mut rec = csv::StringRecord::new();
        let mut row = 2;
        while r.read_record(&mut rec).map_err(|e| DatasetError::Content(format!("{} row {row}: {e}", p.display())))? {
            if rec.len() != w.columns.len() {
                return Err(DatasetError::Content(format!(
                    "{} row {row}: {} fields, the header {}",
                    p.display(),
                    rec.len(),
                    w.columns.len()
                )));
            }
            w.parquet_row(|k, b, name| b.push_text(name, &rec[k]))?;
            row += 1;
        }
        Ok(w)
    }

    fn open(out: &Path, columns: Vec<Column>, csv: File, csv_bytes: u64) -> Result<Self, DatasetError> {
        let p = out.join(PARQUET_PART);
        let file = File::create(&p).map_err(file_err(&p))?;
        let parquet = parquet_writer(file, &columns)?;
        let buffers = columns.iter().map(|c| ColumnBuffer::new(c.ty)).collect();
        Ok(Self {
            out: out.into(),
            columns,
            csv: BufWriter::with_capacity(1 << 20, csv),
            csv_bytes,
            parquet,
            buffers,
            buffered: 0,
            line: Vec::new(),
            cell: String::new(),
        })
    }

    /// Appends bytes to the CSV part, counting them.
    fn append(&mut self, bytes: &[u8]) -> Result<(), DatasetError> {
        self.csv.write_all(bytes).map_err(file_err(&self.out.join(CSV_PART)))?;
        self.csv_bytes += bytes.len() as u64;
        Ok(())
    }

    /// Appends one line of CSV text and its line end.
    fn csv_line(&mut self, line: &str) -> Result<(), DatasetError> {
        self.append(line.as_bytes())?;
        self.append(b"\n")
    }

    fn parquet_row(
        &mut self,
        mut push: impl FnMut(usize, &mut ColumnBuffer, &str) -> Result<(), DatasetError>,
    ) -> Result<(), DatasetError> {
        for (k, b) in self.buffers.iter_mut().enumerate() {
            push(k, b, &self.columns[k].name)?;
        }
        self.buffered += 1;
        if self.buffered == ROW_GROUP {
            self.flush_row_group()?;
        }
        Ok(())
    }

    /// Appends one row: its CSV line ([`format_row`]) and its cells.
    pub fn push(&mut self, cells: &[Cell]) -> Result<(), DatasetError> {
        let mut line = std::mem::take(&mut self.line);
        format_row(cells, &mut line, &mut self.cell)?;
        let pushed = self.push_formatted(&line, cells);
        self.line = line;
        pushed
    }

    /// Appends one row whose CSV line [`format_row`] made (rows can be formatted in parallel).
    pub fn push_formatted(&mut self, line: &[u8], cells: &[Cell]) -> Result<(), DatasetError> {
        self.append(line)?;
        self.parquet_row(|k, b, name| b.push_cell(name, &cells[k]))
    }

    /// Appends one row given as CSV text (a merge's rows, as the shards wrote them).
    pub fn push_line(&mut self, line: &str) -> Result<(), DatasetError> {
        self.csv_line(line)?;
        let mut r = csv::ReaderBuilder::new().has_headers(false).from_reader(line.as_bytes());
        let rec = r
            .records()
            .next()
            .ok_or_else(|| DatasetError::Content("an empty row".into()))?
            .map_err(|e| DatasetError::Content(e.to_string()))?;
        if rec.len() != self.columns.len() {
            return Err(DatasetError::Content(format!(
                "a row of {} fields, the header {}",
                rec.len(),
                self.columns.len()
            )));
        }
        self.parquet_row(|k, b, name| b.push_text(name, &rec[k]))
    }

    fn flush_row_group(&mut self) -> Result<(), DatasetError> {
        if self.buffered == 0 {
            return Ok(());
        }
        let mut rg = self.parquet.next_row_group()?;
        let mut k = 0;
        while let Some(mut col) = rg.next_column()? {
            self.buffers[k].write(&mut col)?;
            col.close()?;
            k += 1;
        }
        rg.close()?;
        self.buffered = 0;
        Ok(())
    }

    /// The CSV part made durable; returns its length, which a manifest may now count.
    pub fn sync(&mut self) -> Result<u64, DatasetError> {
        let p = self.out.join(CSV_PART);
        self.csv.flush().map_err(file_err(&p))?;
        self.csv.get_ref().sync_data().map_err(file_err(&p))?;
        Ok(self.csv_bytes)
    }

    /// Closes both tables, renames them into place and writes `results.schema.json`.
    pub fn finish(mut self) -> Result<(), DatasetError> {
        self.sync()?;
        self.flush_row_group()?;
        let file = self.parquet.into_inner()?;
        let pq = self.out.join(PARQUET_PART);
        file.sync_all().map_err(file_err(&pq))?;
        let p = self.out.join("results.schema.json");
        write_atomic(&p, serde_json::to_string_pretty(&schema_json(&self.columns)).expect("serialisable").as_bytes())
            .map_err(file_err(&p))?;
        for (from, to) in [(CSV_PART, "results.csv"), (PARQUET_PART, "results.parquet")] {
            std::fs::rename(self.out.join(from), self.out.join(to)).map_err(|source| DatasetError::Rename {
                from: self.out.join(from),
                to,
                source,
            })?;
        }
        // the renames are durable once the folder is
        if let Ok(d) = File::open(&self.out) {
            let _ = d.sync_all();
        }
        Ok(())
    }
}

impl ResultsWriter {
    /// Starts the tables in `out` for rows under this CSV header (the columns as [`super::results::column`] names them).
    pub fn for_header(out: &Path, header: &str) -> Result<Self, DatasetError> {
        let names = Table::parse(&format!("{header}\n")).map_err(|e| DatasetError::Content(e.to_string()))?.header;
        let columns: Vec<Column> = names.iter().map(|h| super::results::column(h)).collect();
        Self::create(out, columns, header)
    }
}

/// One row's CSV line with its line end, into `line` (cleared first; `cell` is scratch): the quoting
/// of [`super::results::csv_line`], the cells as [`Cell::csv`] writes them.
pub fn format_row(cells: &[Cell], line: &mut Vec<u8>, cell: &mut String) -> Result<(), DatasetError> {
    let row_err = |e: csv::Error| DatasetError::Content(e.to_string());
    use std::fmt::Write as _;
    line.clear();
    let mut row =
        csv::WriterBuilder::new().buffer_capacity(1024).terminator(csv::Terminator::Any(b'\n')).from_writer(line);
    for c in cells {
        cell.clear();
        match c {
            Cell::Int(i) => write!(cell, "{i}").expect("to a String"),
            Cell::Float(x) if x.is_nan() => {}
            Cell::Float(x) => write!(cell, "{x}").expect("to a String"),
            Cell::Bool(b) => cell.push(if *b { '1' } else { '0' }),
            Cell::Text(t) => cell.push_str(t),
        }
        row.write_field(&*cell).map_err(row_err)?;
    }
    row.write_record(None::<&[u8]>).map_err(row_err)?;
    row.flush().map_err(|e| DatasetError::Content(e.to_string()))
}

fn parquet_writer(file: File, columns: &[Column]) -> Result<SerializedFileWriter<File>, DatasetError> {
    let fields = columns
        .iter()
        .map(|c| {
            let (physical, logical) = match c.ty {
                ColType::Int => (Physical::INT64, None),
                ColType::Float => (Physical::DOUBLE, None),
                ColType::Bool => (Physical::BOOLEAN, None),
                ColType::Text => (Physical::BYTE_ARRAY, Some(LogicalType::String)),
            };
            Type::primitive_type_builder(&c.name, physical)
                .with_repetition(Repetition::OPTIONAL)
                .with_logical_type(logical)
                .build()
                .map(Arc::new)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let message = Arc::new(Type::group_type_builder("results").with_fields(fields).build()?);
    let units: serde_json::Map<String, serde_json::Value> =
        columns.iter().map(|c| (c.name.clone(), c.unit.clone().into())).collect();
    let props = WriterProperties::builder()
        .set_created_by(format!("mrasweep {}", env!("CARGO_PKG_VERSION")))
        .set_key_value_metadata(Some(vec![
            KeyValue::new("mrasweep.schema".into(), schema_json(columns).to_string()),
            KeyValue::new("mrasweep.units".into(), serde_json::Value::Object(units).to_string()),
        ]))
        .build();
    Ok(SerializedFileWriter::new(file, message, Arc::new(props))?)
}
