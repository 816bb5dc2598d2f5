//! `mrasweep merge DIR...`: shards of one study → one results table, after checking that the
//! fingerprints match and that every instance is there exactly once.

use super::run::Manifest;
use std::path::{Path, PathBuf};

pub struct Merged {
    pub manifest: Manifest,
    pub header: String,
    /// Rows in id order.
    pub rows: Vec<String>,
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
    let n = first.instances_total as usize;
    let mut seen: Vec<Option<String>> = vec![None; n];
    let mut header: Option<String> = None;
    for d in dirs {
        let p = d.join("results.csv");
        let text = std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?;
        let mut lines = text.lines();
        let h = lines.next().ok_or_else(|| format!("{}: empty", p.display()))?.to_string();
        if let Some(h0) = &header {
            if &h != h0 {
                return Err(format!("{}: another header than the first shard's", p.display()));
            }
        } else {
            header = Some(h);
        }
        for l in lines.filter(|l| !l.is_empty()) {
            let id: usize = l
                .split(',')
                .next()
                .and_then(|x| x.parse().ok())
                .ok_or_else(|| format!("{}: a row without an id", p.display()))?;
            if id >= n {
                return Err(format!("{}: instance {id} beyond the study's {n}", p.display()));
            }
            if seen[id].is_some() {
                return Err(format!("instance {id} appears twice (again in {})", p.display()));
            }
            seen[id] = Some(l.to_string());
        }
    }
    let missing: Vec<usize> = seen.iter().enumerate().filter(|(_, r)| r.is_none()).map(|(i, _)| i).take(10).collect();
    if !missing.is_empty() {
        let count = seen.iter().filter(|r| r.is_none()).count();
        return Err(format!("{count} instance(s) missing, e.g. {missing:?}: a shard is absent"));
    }
    let mut manifest = first.clone();
    manifest.shard = super::run::Shard::WHOLE;
    manifest.ids = (0, n as u64);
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
    Ok(Merged { manifest, header: header.unwrap_or_default(), rows: seen.into_iter().map(|r| r.unwrap()).collect() })
}

impl Merged {
    /// Writes the merged results (results.csv, .parquet, .schema.json) into `out`, which must be
    /// absent or empty: a merge never mixes with another folder's files.
    pub fn write(&self, out: &Path) -> Result<(), String> {
        empty_out(out)?;
        std::fs::create_dir_all(out).map_err(|e| format!("creating {}: {e}", out.display()))?;
        let mut text = self.header.clone();
        text.push('\n');
        for r in &self.rows {
            text.push_str(r);
            text.push('\n');
        }
        super::dataset::write_results(out, &text)
    }
}

/// A merge's output folder: absent or empty.
pub fn empty_out(out: &Path) -> Result<(), String> {
    if out.exists() && std::fs::read_dir(out).map(|mut d| d.next().is_some()).unwrap_or(false) {
        return Err(format!("--out {} exists and is not empty", out.display()));
    }
    Ok(())
}
