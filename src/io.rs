//! Files: atomic writes (temporary name, then rename), trace CSV, replay CSV.

use crate::model::{Replay, TraceRow};
use std::path::Path;

/// Writes `bytes` to `path` through a temporary file of a unique name in the same folder, synced to
/// disk before it is renamed over `path`: an interrupted run never leaves half a file, and two
/// processes (shards on a shared file system, an NFS or Lustre client) never see one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let prefix = format!(".{name}.");
    let mut b = tempfile::Builder::new();
    b.prefix(&prefix).suffix(".tmp");
    // 0666 before the umask, as any created file (tempfile's own default is 0600, kept by the
    // rename: a group on a shared cluster could not read the results)
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = b.tempfile_in(dir)?;
    tmp.write_all(bytes)?;
    tmp.as_file().sync_all()?;
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

pub const TRACE_HEADER: &str = "t_s,w_ref_rad_s,w_m_rad_s,w_m_hat_rad_s,t_load_nm,t_e_nm,t_r_s,t_r_hat_s,psi_r_mag_wb,psi_v_mag_wb,psi_i_mag_wb,psi_r_alpha_wb,psi_r_beta_wb,psi_v_alpha_wb,psi_v_beta_wb,psi_i_alpha_wb,psi_i_beta_wb,psi_s_alpha_wb,psi_s_beta_wb,psi_s_vm_alpha_wb,psi_s_vm_beta_wb,i_alpha_a,i_beta_a,i_m_ref_a,i_t_ref_a,u_alpha_v,u_beta_v,t_scenario_s,w_m_hat_min_rad_s,w_m_hat_max_rad_s,i_t_ref_min_a,i_t_ref_max_a";

/// The trace as CSV text, columns as [`TRACE_HEADER`] (`t_scenario_s`: the time from the end of the
/// start sequence, equal to `t_s` for an immediate start; then the extremes of ω̂_m and i_sT* over
/// each row's samples, which a decimated trace would otherwise alias).
pub fn trace_csv(trace: &[TraceRow]) -> String {
    use std::fmt::Write;
    let mut s = String::with_capacity(trace.len() * 300 + 400);
    s.push_str(TRACE_HEADER);
    s.push('\n');
    for r in trace {
        let v = [
            r.time_s,
            r.w_ref_rad_s,
            r.w_m_rad_s,
            r.w_m_hat_rad_s,
            r.t_load_nm,
            r.t_e_nm,
            r.t_r_s,
            r.t_r_hat_s,
            r.psi_r_mag_wb,
            r.psi_v_mag_wb,
            r.psi_i_mag_wb,
            r.psi_r_alpha_wb,
            r.psi_r_beta_wb,
            r.psi_v_alpha_wb,
            r.psi_v_beta_wb,
            r.psi_i_alpha_wb,
            r.psi_i_beta_wb,
            r.psi_s_alpha_wb,
            r.psi_s_beta_wb,
            r.psi_s_vm_alpha_wb,
            r.psi_s_vm_beta_wb,
            r.i_alpha_a,
            r.i_beta_a,
            r.i_m_ref_a,
            r.i_t_ref_a,
            r.u_alpha_v,
            r.u_beta_v,
            r.t_scenario_s,
            r.w_m_hat_min_rad_s,
            r.w_m_hat_max_rad_s,
            r.i_t_ref_min_a,
            r.i_t_ref_max_a,
        ];
        for (n, x) in v.iter().enumerate() {
            if n > 0 {
                s.push(',');
            }
            let _ = write!(s, "{x:.7e}");
        }
        s.push('\n');
    }
    s
}

/// Why a replay CSV cannot be read (the messages name the line; the caller names the file).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("{0}")]
    Read(std::io::Error),
    #[error("line {line}: expected 3 columns t_s,u_alpha_v,u_beta_v, found {found}")]
    Columns { line: usize, found: usize },
    #[error("line {line}: `{cell}` is not a number")]
    NotANumber { line: usize, cell: String },
    #[error("line {line}: `{cell}` is not a finite number")]
    NotFinite { line: usize, cell: String },
    #[error("line {line}: t_s = {t} is negative or earlier than the row before")]
    Earlier { line: usize, t: f64 },
    #[error("line {line}: t_s = {t} lies beyond 2^32 samples")]
    Beyond { line: usize, t: f64 },
    #[error("no rows")]
    Empty,
}

/// Reads a replay CSV (`t_s,u_alpha_v,u_beta_v`, header line optional, times not decreasing) into
/// the first sample each row is in force at: a row holds from the first sample whose time is not
/// before its `t_s` (k₀ = ⌈t_s/T_s⌉, within 1e-9 of a sample counting as on it) until the next row
/// takes over, so at every sample the last row at or before the sample time applies.
pub fn read_replay_csv(path: &Path, t_s_s: f64) -> Result<Replay, ReplayError> {
    let text = std::fs::read_to_string(path).map_err(ReplayError::Read)?;
    let mut out: Replay = Vec::new();
    let mut t_prev = 0.0;
    // a byte-order mark (spreadsheets write one) is not part of the header
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty()
            || line.starts_with('#')
            || (n == 0 && line.chars().next().is_some_and(|c| c.is_alphabetic()))
        {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let line = n + 1;
        if f.len() != 3 {
            return Err(ReplayError::Columns { line, found: f.len() });
        }
        let parse = |i: usize| -> Result<f64, ReplayError> {
            let cell = f[i].to_string();
            let x: f64 = f[i].parse().map_err(|_| ReplayError::NotANumber { line, cell: cell.clone() })?;
            if x.is_finite() { Ok(x) } else { Err(ReplayError::NotFinite { line, cell }) }
        };
        let (t, a, b) = (parse(0)?, parse(1)?, parse(2)?);
        if t < t_prev {
            return Err(ReplayError::Earlier { line, t });
        }
        let k = (t / t_s_s - 1e-9).ceil().max(0.0);
        if k > u32::MAX as f64 {
            return Err(ReplayError::Beyond { line, t });
        }
        out.push((k as u32, a, b));
        t_prev = t;
    }
    if out.is_empty() {
        return Err(ReplayError::Empty);
    }
    Ok(out)
}

/// The note a replay file gets when some of its rows exceed the inverter's limit |u| ≤ u_dc/√3,
/// where they are clamped (as any commanded vector is).
pub fn replay_clamp_note(name: &str, rows: &Replay, u_dc_v: f64) -> Option<String> {
    let limit = u_dc_v / 3f64.sqrt();
    let over = rows.iter().filter(|&&(_, a, b)| a.hypot(b) > limit).count();
    (over > 0).then(|| {
        format!("{name}: {over} of {} rows exceed |u| ≤ u_dc/√3 = {limit:.1} V and are clamped to it", rows.len())
    })
}

/// The UTC calendar time now: (year, month, day, hour, minute, second).
fn utc_now() -> (i64, i64, i64, i64, i64, i64) {
    let secs =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0) as i64;
    let (days, rem) = (secs.div_euclid(86400), secs.rem_euclid(86400));
    // civil-from-days (H. Hinnant)
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    (y, m, d, rem / 3600, rem % 3600 / 60, rem % 60)
}

/// `YYYYmmdd-HHMMSS` (UTC) for default output folder names.
pub fn timestamp() -> String {
    let (y, m, d, hh, mm, ss) = utc_now();
    format!("{y:04}{m:02}{d:02}-{hh:02}{mm:02}{ss:02}")
}

/// ISO 8601 UTC time, `YYYY-mm-ddTHH:MM:SSZ`.
pub fn utc_iso() -> String {
    let (y, m, d, hh, mm, ss) = utc_now();
    format!("{y:04}-{m:02}-{d:02}T{hh:02}:{mm:02}:{ss:02}Z")
}

/// This machine's host name (empty when it cannot be read).
pub fn host_name() -> String {
    std::env::var("HOSTNAME")
        .ok()
        .filter(|h| !h.is_empty())
        .or_else(|| std::fs::read_to_string("/proc/sys/kernel/hostname").ok().map(|h| h.trim().to_string()))
        .or_else(|| std::fs::read_to_string("/etc/hostname").ok().map(|h| h.trim().to_string()))
        .unwrap_or_default()
}
