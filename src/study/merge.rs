//! `mrasweep merge DIR...`: shards of one study → one results table, after checking that the
//! fingerprints match and that every instance is there exactly once.

use super::dataset::DatasetError;
use super::run::Manifest;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why shard folders could not be merged (every message names the folder or file).
#[derive(Debug, Error)]
pub enum MergeError {
    #[error("merge needs at least one shard folder")]
    NoShards,
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: empty", .0.display())]
    Empty(PathBuf),
    #[error(transparent)]
    Manifest(#[from] super::manifest::ManifestError),
    #[error("{}: fingerprint {got} differs from {want} ({}): not shards of one study", dir.display(), first.display())]
    Fingerprint { dir: PathBuf, got: String, want: String, first: PathBuf },
    #[error("{}: shard {index}/{count} is not complete ({done} batches done); rerun it first", dir.display())]
    Incomplete { dir: PathBuf, index: u32, count: u32, done: u64 },
    #[error("{}: another header than the first shard's", .0.display())]
    Header(PathBuf),
    #[error("{}: a row without an id", .0.display())]
    NoId(PathBuf),
    #[error("{}: instance {id} beyond the study's {n}", path.display())]
    Beyond { path: PathBuf, id: u64, n: u64 },
    #[error("instance {id} appears twice (again in {})", path.display())]
    Twice { path: PathBuf, id: u64 },
    #[error("{}: instance {id} after instance {last}: rows out of id order", path.display())]
    Order { path: PathBuf, id: u64, last: u64 },
    #[error("{count} instance(s) missing, e.g. {some:?}: a shard is absent")]
    Missing { count: usize, some: Vec<u64> },
    #[error("{}: instance {id} where {next} belongs: the shards overlap", dir.display())]
    Overlap { dir: PathBuf, id: u64, next: u64 },
    #[error("creating {}: {source}", path.display())]
    Create { path: PathBuf, source: std::io::Error },
    #[error("--out {} exists and is not empty", .0.display())]
    NotEmpty(PathBuf),
    #[error("{0}")]
    Dataset(#[from] DatasetError),
}

pub struct Merged {
    pub manifest: Manifest,
    pub header: String,
    /// The shard folders in id order: their rows, one after another, are the study's in id order.
    shards: Vec<PathBuf>,
    instances: u64,
    /// A refined study's rows, each once, in (level, id) order: a whole run's order.
    refined: Option<Vec<String>>,
}

/// A results file's lines after its header, read one at a time.
fn rows_of(p: &Path) -> Result<(String, impl Iterator<Item = Result<String, MergeError>> + use<>), MergeError> {
    use std::io::BufRead;
    let io = |source| MergeError::Io { path: p.to_path_buf(), source };
    let f = std::fs::File::open(p).map_err(io)?;
    let mut lines = std::io::BufReader::with_capacity(1 << 20, f).lines();
    let header = lines.next().ok_or_else(|| MergeError::Empty(p.to_path_buf()))?.map_err(io)?;
    let path = p.to_path_buf();
    Ok((
        header,
        lines
            .map(move |l| l.map_err(|source| MergeError::Io { path: path.clone(), source }))
            .filter(|l| !matches!(l, Ok(l) if l.is_empty())),
    ))
}

pub fn merge(dirs: &[PathBuf]) -> Result<Merged, MergeError> {
    if dirs.is_empty() {
        return Err(MergeError::NoShards);
    }
    let manifests: Vec<Manifest> = dirs.iter().map(|d| Manifest::read(d)).collect::<Result<_, _>>()?;
    let first = &manifests[0];
    for (d, m) in dirs.iter().zip(&manifests) {
        if m.fingerprint != first.fingerprint {
            return Err(MergeError::Fingerprint {
                dir: d.clone(),
                got: m.fingerprint.clone(),
                want: first.fingerprint.clone(),
                first: dirs[0].clone(),
            });
        }
        if !m.complete {
            return Err(MergeError::Incomplete {
                dir: d.clone(),
                index: m.shard.index,
                count: m.shard.count,
                done: m.batches_done,
            });
        }
    }
    if first.study.refine.is_some() {
        return merge_refined(dirs, &manifests);
    }
    // each shard's rows once through: ids within the study, each once, ascending within a shard
    let n = first.instances_total;
    let mut seen = vec![0u64; n.div_ceil(64) as usize];
    let mut header: Option<String> = None;
    let mut firsts: Vec<(u64, PathBuf)> = Vec::new();
    for d in dirs {
        let p = d.join("results.csv");
        let (h, rows) = rows_of(&p)?;
        if let Some(h0) = &header {
            if &h != h0 {
                return Err(MergeError::Header(p));
            }
        } else {
            header = Some(h);
        }
        let mut last: Option<u64> = None;
        for l in rows {
            let l = l?;
            let id: u64 =
                l.split(',').next().and_then(|x| x.parse().ok()).ok_or_else(|| MergeError::NoId(p.clone()))?;
            if id >= n {
                return Err(MergeError::Beyond { path: p, id, n });
            }
            let (w, bit) = ((id / 64) as usize, 1u64 << (id % 64));
            if seen[w] & bit != 0 {
                return Err(MergeError::Twice { path: p, id });
            }
            seen[w] |= bit;
            if let Some(last) = last.filter(|&x| x >= id) {
                return Err(MergeError::Order { path: p, id, last });
            }
            if last.is_none() {
                firsts.push((id, d.clone()));
            }
            last = Some(id);
        }
    }
    let missing_ids = (0..n).filter(|&id| seen[(id / 64) as usize] & (1 << (id % 64)) == 0);
    let count = missing_ids.clone().count();
    if count > 0 {
        let missing: Vec<u64> = missing_ids.take(10).collect();
        return Err(MergeError::Missing { count, some: missing });
    }
    // shards hold contiguous id ranges: in order of their first ids, their rows are in id order
    firsts.sort();
    let mut manifest = merged_manifest(&manifests);
    manifest.ids = (0, n);
    Ok(Merged {
        manifest,
        header: header.unwrap_or_default(),
        shards: firsts.into_iter().map(|f| f.1).collect(),
        instances: n,
        refined: None,
    })
}

/// Every engine and build of the shards, not only the first's (shards may come from different
/// machines), and the summed timings.
fn merged_manifest(manifests: &[Manifest]) -> Manifest {
    let mut manifest = manifests[0].clone();
    manifest.shard = super::run::Shard::WHOLE;
    let all = |f: fn(&Manifest) -> &String| {
        manifests
            .iter()
            .map(f)
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .cloned()
            .collect::<Vec<_>>()
            .join(" + ")
    };
    manifest.engine = all(|m| &m.engine);
    manifest.numerics = all(|m| &m.numerics);
    manifest.tool_version = all(|m| &m.tool_version);
    manifest.git_revision = all(|m| &m.git_revision);
    manifest.timings.simulate_s = manifests.iter().map(|m| m.timings.simulate_s).sum();
    manifest.timings.expand_s = manifests.iter().map(|m| m.timings.expand_s).sum();
    manifest.timings.write_s = manifests.iter().map(|m| m.timings.write_s).sum();
    manifest
}

/// Shards of a refined study: each holds a range of coarse cells; together they must cover every
/// cell once. A node on the edge of two shards' cells is in both, with one id: kept once (its two
/// rows must agree). Rows come out in (level, id) order, a whole run's.
fn merge_refined(dirs: &[PathBuf], manifests: &[Manifest]) -> Result<Merged, MergeError> {
    let first = &manifests[0];
    let n_grid = first.instances_total;
    let mut ranges: Vec<((u64, u64), PathBuf)> = Vec::new();
    for (d, m) in dirs.iter().zip(manifests) {
        let cells = m.refine.as_ref().map_or(m.ids, |r| r.cells);
        ranges.push((cells, d.clone()));
    }
    ranges.sort();
    let plan = super::expand::plan_unvalidated(first.study.clone())
        .map_err(|e| MergeError::Dataset(DatasetError::Content(format!("the shards' study: {e}"))))?;
    let n_cells = plan.refine.as_ref().map_or(0, |r| r.n_cells());
    let mut next = 0u64;
    for ((lo, hi), d) in &ranges {
        if *lo != next {
            if *lo > next {
                return Err(MergeError::Missing { count: (*lo - next) as usize, some: vec![next] });
            }
            return Err(MergeError::Overlap { dir: d.clone(), id: *lo, next });
        }
        next = *hi;
    }
    if next != n_cells {
        return Err(MergeError::Missing { count: (n_cells - next) as usize, some: vec![next] });
    }
    let mut header: Option<String> = None;
    let mut rows: std::collections::BTreeMap<(i64, u64), String> = Default::default();
    let mut level_col = None;
    for d in dirs {
        let p = d.join("results.csv");
        let (h, lines) = rows_of(&p)?;
        match &header {
            Some(h0) if &h != h0 => return Err(MergeError::Header(p)),
            Some(_) => {}
            None => {
                level_col = h.split(',').position(|c| c == super::row::REFINE_LEVEL);
                header = Some(h);
            }
        }
        let lc = level_col.ok_or_else(|| MergeError::Header(p.clone()))?;
        for l in lines {
            let l = l?;
            let id: u64 =
                l.split(',').next().and_then(|x| x.parse().ok()).ok_or_else(|| MergeError::NoId(p.clone()))?;
            // the row's cells as the csv crate reads them (a text cell may quote a comma)
            let level: i64 = csv::ReaderBuilder::new()
                .has_headers(false)
                .from_reader(l.as_bytes())
                .records()
                .next()
                .and_then(|r| r.ok())
                .and_then(|r| r.get(lc).and_then(|x| x.parse().ok()))
                .ok_or_else(|| MergeError::NoId(p.clone()))?;
            match rows.get(&(level, id)) {
                Some(seen) if *seen != l => return Err(MergeError::Twice { path: p, id }),
                Some(_) => {}
                None => {
                    rows.insert((level, id), l);
                }
            }
        }
    }
    let grid = rows.keys().filter(|k| k.1 < n_grid).count() as u64;
    if grid != n_grid {
        let have: std::collections::HashSet<u64> = rows.keys().map(|k| k.1).collect();
        let some: Vec<u64> = (0..n_grid).filter(|i| !have.contains(i)).take(10).collect();
        return Err(MergeError::Missing { count: (n_grid - grid) as usize, some });
    }
    let mut manifest = merged_manifest(manifests);
    manifest.ids = (0, n_cells);
    let mut per_level: Vec<u64> = Vec::new();
    for (level, _) in rows.keys() {
        let l = *level as usize;
        if per_level.len() <= l {
            per_level.resize(l + 1, 0);
        }
        per_level[l] += 1;
    }
    let records: Vec<&super::manifest::RefineRecord> = manifests.iter().filter_map(|m| m.refine.as_ref()).collect();
    manifest.refine = Some(super::manifest::RefineRecord {
        cells: (0, n_cells),
        rounds: per_level,
        level: records.iter().map(|r| r.level).min().unwrap_or(0),
        levels: records.first().map_or(0, |r| r.levels),
        budget: records.iter().map(|r| r.budget).sum::<Option<u64>>(),
        budget_hit: records.iter().any(|r| r.budget_hit),
    });
    let instances = rows.len() as u64;
    Ok(Merged {
        manifest,
        header: header.unwrap_or_default(),
        shards: Vec::new(),
        instances,
        refined: Some(rows.into_values().collect()),
    })
}

impl Merged {
    /// The number of instances merged.
    pub fn instances(&self) -> u64 {
        self.instances
    }

    /// Writes the merged results (results.csv, .parquet, .schema.json) into `out`, which must be
    /// absent or empty: a merge never mixes with another folder's files. The shards' rows are
    /// streamed through, in id order, as they were written.
    pub fn write(&self, out: &Path) -> Result<(), MergeError> {
        empty_out(out)?;
        std::fs::create_dir_all(out).map_err(|source| MergeError::Create { path: out.to_path_buf(), source })?;
        let mut w = super::dataset::ResultsWriter::for_header(out, &self.header)?;
        if let Some(rows) = &self.refined {
            for l in rows {
                w.push_line(l)?;
            }
            return Ok(w.finish()?);
        }
        let mut next = 0u64;
        for d in &self.shards {
            let (_, rows) = rows_of(&d.join("results.csv"))?;
            for l in rows {
                let l = l?;
                let id: u64 = l.split(',').next().and_then(|x| x.parse().ok()).unwrap_or(u64::MAX);
                if id != next {
                    return Err(MergeError::Overlap { dir: d.clone(), id, next });
                }
                w.push_line(&l)?;
                next += 1;
            }
        }
        Ok(w.finish()?)
    }
}

/// A merge's output folder: absent or empty.
pub fn empty_out(out: &Path) -> Result<(), MergeError> {
    if out.exists() && std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false) {
        return Err(MergeError::NotEmpty(out.to_path_buf()));
    }
    Ok(())
}
