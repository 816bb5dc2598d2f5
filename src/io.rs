//! Files: atomic writes (temporary name, then rename), trace CSV, replay CSV.

use crate::model::{Replay, TraceRow};
use std::path::Path;

/// Writes `bytes` to `path` through a temporary file in the same folder, so an interrupted run never
/// leaves half a file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path)
}

pub const TRACE_HEADER: &str = "t_s,w_ref_rad_s,w_m_rad_s,w_m_hat_rad_s,t_load_nm,t_e_nm,t_r_s,t_r_hat_s,psi_r_mag_wb,psi_v_mag_wb,psi_i_mag_wb,psi_r_alpha_wb,psi_r_beta_wb,psi_v_alpha_wb,psi_v_beta_wb,psi_i_alpha_wb,psi_i_beta_wb,psi_s_alpha_wb,psi_s_beta_wb,psi_s_vm_alpha_wb,psi_s_vm_beta_wb,i_alpha_a,i_beta_a,i_m_ref_a,i_t_ref_a,u_alpha_v,u_beta_v";

/// The trace as CSV text, columns as [`TRACE_HEADER`].
pub fn trace_csv(trace: &[TraceRow]) -> String {
    use std::fmt::Write;
    let mut s = String::with_capacity(trace.len() * 300 + 400);
    s.push_str(TRACE_HEADER);
    s.push('\n');
    for r in trace {
        let v = [
            r.t_s,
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

/// Reads a replay CSV (`t_s,u_alpha_v,u_beta_v`, header line optional, times increasing) into the
/// sample index each row starts at.
pub fn read_replay_csv(path: &Path, t_s_s: f64) -> Result<Replay, String> {
    let name = path.display();
    let text = std::fs::read_to_string(path).map_err(|e| format!("controller.replay_csv = {name}: {e}"))?;
    let mut out: Replay = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty()
            || line.starts_with('#')
            || (n == 0 && line.chars().next().is_some_and(|c| c.is_alphabetic()))
        {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let parse = |i: usize| -> Result<f64, String> {
            let x: f64 = f
                .get(i)
                .ok_or_else(|| format!("{name} line {}: expected 3 columns t_s,u_alpha_v,u_beta_v", n + 1))?
                .parse()
                .map_err(|_| format!("{name} line {}: `{}` is not a number", n + 1, f[i]))?;
            if x.is_finite() { Ok(x) } else { Err(format!("{name} line {}: non-finite value", n + 1)) }
        };
        let (t, a, b) = (parse(0)?, parse(1)?, parse(2)?);
        let k = (t / t_s_s).round();
        if k < 0.0 || out.last().is_some_and(|&(k0, _, _)| (k as u32) < k0) {
            return Err(format!("{name} line {}: t_s = {t} is negative or earlier than the row before", n + 1));
        }
        out.push((k as u32, a, b));
    }
    if out.is_empty() {
        return Err(format!("controller.replay_csv = {name}: no rows"));
    }
    Ok(out)
}

/// `YYYYmmdd-HHMMSS` (UTC) for default output folder names.
pub fn timestamp() -> String {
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
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}
