//! A finished results table on disk: `results.csv`, `results.parquet` (typed columns: INT64, DOUBLE,
//! BOOLEAN, UTF-8 strings; missing values null) and `results.schema.json` (each column's type, unit and
//! meaning), all from the one column table of [`super::results`]. The Parquet file carries the schema
//! and the units as file key-value metadata (`mrasweep.schema`, `mrasweep.units`): Parquet itself has
//! no per-field metadata without Arrow's embedded schema, which needs the `arrow` feature (heavy).

use super::results::{ColType, Column, Table, column, schema_json};
use crate::io::write_atomic;
use parquet::basic::{LogicalType, Repetition, Type as Physical};
use parquet::data_type::{BoolType, ByteArray, ByteArrayType, DoubleType, Int64Type};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::Type;
use std::path::Path;
use std::sync::Arc;

/// Rows per Parquet row group.
const ROW_GROUP: usize = 65_536;

/// Writes `results.csv` (the text as given), `results.parquet` and `results.schema.json` into `out`.
pub fn write_results(out: &Path, csv_text: &str) -> Result<(), String> {
    let table = Table::parse(csv_text)?;
    let columns: Vec<Column> = table.header.iter().map(|h| column(h)).collect();
    let p = out.join("results.csv");
    write_atomic(&p, csv_text.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
    let p = out.join("results.schema.json");
    let schema = schema_json(&columns);
    write_atomic(&p, serde_json::to_string_pretty(&schema).expect("serialisable").as_bytes())
        .map_err(|e| format!("{}: {e}", p.display()))?;
    let p = out.join("results.parquet");
    let bytes = parquet_bytes(&table, &columns, &schema).map_err(|e| format!("{}: {e}", p.display()))?;
    write_atomic(&p, &bytes).map_err(|e| format!("{}: {e}", p.display()))
}

fn parquet_bytes(table: &Table, columns: &[Column], schema: &serde_json::Value) -> Result<Vec<u8>, String> {
    let err = |e: parquet::errors::ParquetError| e.to_string();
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
        .collect::<Result<Vec<_>, _>>()
        .map_err(err)?;
    let message = Arc::new(Type::group_type_builder("results").with_fields(fields).build().map_err(err)?);
    let units: serde_json::Map<String, serde_json::Value> =
        columns.iter().map(|c| (c.name.clone(), c.unit.clone().into())).collect();
    let props = WriterProperties::builder()
        .set_created_by(format!("mrasweep {}", env!("CARGO_PKG_VERSION")))
        .set_key_value_metadata(Some(vec![
            KeyValue::new("mrasweep.schema".into(), schema.to_string()),
            KeyValue::new("mrasweep.units".into(), serde_json::Value::Object(units).to_string()),
        ]))
        .build();
    let mut w = SerializedFileWriter::new(Vec::new(), message, Arc::new(props)).map_err(err)?;
    for rows in table.rows.chunks(ROW_GROUP) {
        let mut rg = w.next_row_group().map_err(err)?;
        let mut k = 0;
        while let Some(mut col) = rg.next_column().map_err(err)? {
            let cells: Vec<&str> = rows.iter().map(|r| r[k].as_str()).collect();
            let def: Vec<i16> = cells.iter().map(|c| !c.is_empty() as i16).collect();
            let present = cells.iter().filter(|c| !c.is_empty());
            let bad = |c: &str| format!("column {}: `{c}` is not a {:?}", columns[k].name, columns[k].ty);
            match columns[k].ty {
                ColType::Int => {
                    let v: Vec<i64> = present.map(|c| c.parse().map_err(|_| bad(c))).collect::<Result<_, _>>()?;
                    col.typed::<Int64Type>().write_batch(&v, Some(&def), None).map_err(err)?;
                }
                ColType::Float => {
                    let v: Vec<f64> = present.map(|c| c.parse().map_err(|_| bad(c))).collect::<Result<_, _>>()?;
                    col.typed::<DoubleType>().write_batch(&v, Some(&def), None).map_err(err)?;
                }
                ColType::Bool => {
                    let v: Vec<bool> = present
                        .map(|c| match *c {
                            "1" | "true" => Ok(true),
                            "0" | "false" => Ok(false),
                            _ => Err(bad(c)),
                        })
                        .collect::<Result<_, _>>()?;
                    col.typed::<BoolType>().write_batch(&v, Some(&def), None).map_err(err)?;
                }
                ColType::Text => {
                    let v: Vec<ByteArray> = present.map(|c| ByteArray::from(*c)).collect();
                    col.typed::<ByteArrayType>().write_batch(&v, Some(&def), None).map_err(err)?;
                }
            }
            col.close().map_err(err)?;
            k += 1;
        }
        rg.close().map_err(err)?;
    }
    w.into_inner().map_err(err)
}
