//! `mrasweep merge DIR...`: shards of one study → one results table, after checking that the
//! fingerprints match and that every instance is there exactly once.

use super::run::Manifest;
use std::path::{Path, PathBuf};

pub struct Merged {
    pub manifest: Manifest,
    pub header: String,
    /// The shard folders in id order: their rows, one after another, are the study's in id order.
    shards: Vec<PathBuf>,
    instances: u64,
}

/// A results file's lines after its header, read one at a time.
fn rows_of(p: &Path) -> Result<(String, impl Iterator<Item = Result<String, String>> + use<>), String> {
    use std::io::BufRead;
    let f = std::fs::File::open(p).map_err(|e| format!("{}: {e}", p.display()))?;
    let mut lines = std::io::BufReader::with_capacity(1 << 20, f).lines();
    let shown = p.display().to_string();
    let header = lines.next().ok_or_else(|| format!("{shown}: empty"))?.map_err(|e| format!("{shown}: {e}"))?;
    Ok((
        header,
        lines.map(move |l| l.map_err(|e| format!("{shown}: {e}"))).filter(|l| !matches!(l, Ok(l) if l.is_empty())),
    ))
}

fn read_manifest(dir: &Path) -> Result<Manifest, String> {
    let p = dir.join("manifest.json");
    let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", p.display()))
}

pub fn merge(dirs: &[PathBuf]) -> Result<Merged, String> {
    if dirs.is_empty() {
        return Err("merge needs at least one shard folder".into());
    }
    let manifests: Vec<Manifest> = dirs.iter().map(|d| read_manifest(d)).collect::<Result<_, _>>()?;
    let first = &manifests[0];
    for (d, m) in dirs.iter().zip(&manifests) {
        if m.fingerprint != first.fingerprint {
            return Err(format!(
                "{}: fingerprint {} differs from {} ({}): not shards of one study",
                d.display(),
                m.fingerprint,
                first.fingerprint,
                dirs[0].display()
            ));
        }
        if !m.complete {
            return Err(format!(
                "{}: shard {}/{} is not complete ({} batches done); rerun it first",
                d.display(),
                m.shard.index,
                m.shard.count,
                m.batches_done
            ));
        }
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
                return Err(format!("{}: another header than the first shard's", p.display()));
            }
        } else {
            header = Some(h);
        }
        let mut last: Option<u64> = None;
        for l in rows {
            let l = l?;
            let id: u64 = l
                .split(',')
                .next()
                .and_then(|x| x.parse().ok())
                .ok_or_else(|| format!("{}: a row without an id", p.display()))?;
            if id >= n {
                return Err(format!("{}: instance {id} beyond the study's {n}", p.display()));
            }
            let (w, bit) = ((id / 64) as usize, 1u64 << (id % 64));
            if seen[w] & bit != 0 {
                return Err(format!("instance {id} appears twice (again in {})", p.display()));
            }
            seen[w] |= bit;
            if last.is_some_and(|x| x >= id) {
                return Err(format!(
                    "{}: instance {id} after instance {}: rows out of id order",
                    p.display(),
                    last.unwrap()
                ));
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
        return Err(format!("{count} instance(s) missing, e.g. {missing:?}: a shard is absent"));
    }
    // shards hold contiguous id ranges: in order of their first ids, their rows are in id order
    firsts.sort();
    let mut manifest = first.clone();
    manifest.shard = super::run::Shard::WHOLE;
    manifest.ids = (0, n);
    // shards may come from different machines: record every engine and build, not the first's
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
    Ok(Merged {
        manifest,
        header: header.unwrap_or_default(),
        shards: firsts.into_iter().map(|f| f.1).collect(),
        instances: n,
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
    pub fn write(&self, out: &Path) -> Result<(), String> {
        empty_out(out)?;
        std::fs::create_dir_all(out).map_err(|e| format!("creating {}: {e}", out.display()))?;
        let mut w = super::dataset::ResultsWriter::for_header(out, &self.header).map_err(|e| e.to_string())?;
        let mut next = 0u64;
        for d in &self.shards {
            let (_, rows) = rows_of(&d.join("results.csv"))?;
            for l in rows {
                let l = l?;
                let id: u64 = l.split(',').next().and_then(|x| x.parse().ok()).unwrap_or(u64::MAX);
                if id != next {
                    return Err(format!("{}: instance {id} where {next} belongs: the shards overlap", d.display()));
                }
                w.push_line(&l).map_err(|e| e.to_string())?;
                next += 1;
            }
        }
        w.finish().map_err(|e| e.to_string())
    }
}

/// A merge's output folder: absent or empty.
pub fn empty_out(out: &Path) -> Result<(), String> {
    if out.exists() && std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false) {
        return Err(format!("--out {} exists and is not empty", out.display()));
    }
    Ok(())
}
