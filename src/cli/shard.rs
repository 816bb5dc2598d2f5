//! Which shard this process runs: `--shard i/N`, a Slurm job array's task, a Kubernetes Indexed
//! Job's completion index, or the whole study.

use super::args::RunArgs;
use crate::study::run::{Shard, ShardError};

/// The shard: `--shard`, else Slurm job arrays, else Kubernetes Indexed Jobs, else the whole study.
pub fn resolve_shard(a: &RunArgs) -> Result<Shard, ShardError> {
    if let Some(s) = &a.shard {
        return Shard::parse(s);
    }
    let env = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
    if let (Some(id), Some(count)) = (env("SLURM_ARRAY_TASK_ID"), env("SLURM_ARRAY_TASK_COUNT")) {
        return slurm_shard(
            &id,
            &count,
            env("SLURM_ARRAY_TASK_MIN"),
            env("SLURM_ARRAY_TASK_MAX"),
            env("SLURM_ARRAY_TASK_STEP"),
        );
    }
    if let Some(idx) = env("JOB_COMPLETION_INDEX") {
        let n = a.shard_count.ok_or(ShardError::NeedsCount)?;
        return Shard::parse(&format!("{idx}/{n}"));
    }
    if a.shard_count.is_some() {
        return Err(ShardError::CountAlone);
    }
    Ok(Shard::WHOLE)
}

/// The shard of a Slurm array task: (ID − MIN)/STEP of COUNT, for ranges with or without a step
/// (`0-3`, `1-4`, `0-6:2`, throttled `0-3%2`). An irregular list (`1,4,9`) has no certain mapping and
/// is refused.
pub fn slurm_shard(
    id: &str,
    count: &str,
    min: Option<String>,
    max: Option<String>,
    step: Option<String>,
) -> Result<Shard, ShardError> {
    let num = |var: &'static str, v: &str| -> Result<u64, ShardError> {
        v.trim().parse().map_err(|_| ShardError::Variable { var, value: v.to_string() })
    };
    let id = num("SLURM_ARRAY_TASK_ID", id)?;
    let count = num("SLURM_ARRAY_TASK_COUNT", count)?;
    let min = min.map_or(Ok(0), |m| num("SLURM_ARRAY_TASK_MIN", &m))?;
    let step = step.map_or(Ok(1), |s| num("SLURM_ARRAY_TASK_STEP", &s))?.max(1);
    let max = max.map_or(Ok(min + step * count.saturating_sub(1)), |m| num("SLURM_ARRAY_TASK_MAX", &m))?;
    let regular = max >= min && (max - min) % step == 0 && (max - min) / step + 1 == count;
    if !regular || id < min || (id - min) % step != 0 {
        return Err(ShardError::NotARange { count, min, max, step, id });
    }
    Shard::parse(&format!("{}/{count}", (id - min) / step))
}
