//! The README's Slurm array script under a real single-node Slurm (slurmctld + slurmd + munge, brought
//! up here and stopped by the pids it started): plain, offset, stepped and throttled arrays each run
//! every shard and merge into the unsharded results byte for byte; a task with one CPU runs one worker
//! thread; an irregular list is refused. Without `sbatch` the test prints SKIP — unless REQUIRE_SLURM
//! is set (CI), when it fails.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn the_readme_shows_the_example_script_verbatim() {
    let readme = std::fs::read_to_string(repo().join("docs/guide.md")).unwrap();
    let script = std::fs::read_to_string(repo().join("examples/slurm-array.sh")).unwrap();
    assert!(
        readme.contains(&format!("```sh\n{script}```")),
        "docs/guide.md's Slurm block differs from examples/slurm-array.sh"
    );
}

/// The shard mapping from Slurm's array variables, without a Slurm: a stepped array's task 4 of
/// `0-6:2` runs shard 2/4; an irregular list is refused before anything is created.
#[test]
fn array_variables_map_to_shards_or_are_refused() {
    let dir = std::env::temp_dir().join(format!("mrasweep-slurm-vars-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let study = dir.join("study.toml");
    std::fs::write(&study, STUDY).unwrap();
    let bin = env!("CARGO_BIN_EXE_mrasweep");
    let run = |out: &str, vars: &[(&str, &str)], args: &[&str]| {
        let mut c = Command::new(bin);
        c.env_remove("SLURM_ARRAY_TASK_ID").env_remove("SLURM_ARRAY_TASK_COUNT").env_remove("JOB_COMPLETION_INDEX");
        c.arg("run")
            .arg(&study)
            .args(["--backend", "cpu", "--progress", "none", "--out"])
            .arg(dir.join(out))
            .args(args);
        for (k, v) in vars {
            c.env(k, v);
        }
        c.output().unwrap()
    };
    let array = |id: &'static str, min, max, step, count| {
        vec![
            ("SLURM_ARRAY_TASK_ID", id),
            ("SLURM_ARRAY_TASK_MIN", min),
            ("SLURM_ARRAY_TASK_MAX", max),
            ("SLURM_ARRAY_TASK_STEP", step),
            ("SLURM_ARRAY_TASK_COUNT", count),
        ]
    };
    assert!(run("explicit", &[], &["--shard", "2/4"]).status.success());
    let st = run("stepped", &array("4", "0", "6", "2", "4"), &[]);
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    assert_eq!(results(&dir.join("stepped")), results(&dir.join("explicit")));
    let st = run("offset", &array("3", "1", "4", "1", "4"), &[]);
    assert!(st.status.success());
    assert_eq!(results(&dir.join("offset")), results(&dir.join("explicit")));
    let st = run("list", &array("4", "1", "9", "1", "3"), &[]);
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("--shard i/N"));
    assert!(!dir.join("list").exists());
    // threads: MRASWEEP_THREADS beats SLURM_CPUS_PER_TASK, --threads beats both
    let st = run("threads", &[("SLURM_CPUS_PER_TASK", "1"), ("MRASWEEP_THREADS", "2")], &["--threads", "1"]);
    assert!(String::from_utf8_lossy(&st.stderr).contains("1 CPU threads, from --threads"));
    let st = run("threads2", &[("SLURM_CPUS_PER_TASK", "1"), ("MRASWEEP_THREADS", "2")], &[]);
    assert!(String::from_utf8_lossy(&st.stderr).contains("2 CPU threads, from MRASWEEP_THREADS"));
    let st = run("threads3", &[("SLURM_CPUS_PER_TASK", "x")], &[]);
    assert_eq!(st.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).unwrap();
}

fn have(cmd: &str) -> bool {
    Command::new("sh").arg("-c").arg(format!("command -v {cmd}")).output().is_ok_and(|o| o.status.success())
}

/// A single-node Slurm of its own (ports and state in a temporary folder); stopped on drop.
struct Slurm {
    dir: PathBuf,
    conf: PathBuf,
    pids: Vec<u32>,
}

impl Slurm {
    fn up() -> Result<Self, String> {
        let dir = std::env::temp_dir().join(format!("mrasweep-slurm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for d in ["spool", "state"] {
            std::fs::create_dir_all(dir.join(d)).map_err(|e| e.to_string())?;
        }
        let sh = |c: &str| Command::new("sh").arg("-c").arg(c).output().map_err(|e| e.to_string());
        let host = String::from_utf8_lossy(&sh("hostname -s")?.stdout).trim().to_string();
        let cpus = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        let mut pids = Vec::new();
        // munge: reuse a running munged, else start one
        if !sh("munge -n | unmunge >/dev/null 2>&1")?.status.success() {
            let _ = std::fs::create_dir_all("/run/munge");
            let _ = sh("chown munge:munge /run/munge 2>/dev/null; chmod 0755 /run/munge");
            let pidfile = dir.join("munged.pid");
            let st = sh(&format!("munged --force --pid-file={} 2>&1", pidfile.display()))?;
            if !st.status.success() {
                return Err(format!("munged: {}", String::from_utf8_lossy(&st.stdout)));
            }
            std::thread::sleep(Duration::from_millis(500));
            if let Ok(p) = std::fs::read_to_string(&pidfile) {
                pids.extend(p.trim().parse::<u32>().ok());
            }
            if !sh("munge -n | unmunge >/dev/null 2>&1")?.status.success() {
                return Err("munge does not work after starting munged".into());
            }
        }
        let port = 20000 + std::process::id() % 20000;
        let d = dir.display();
        let conf = dir.join("slurm.conf");
        std::fs::write(
            &conf,
            format!(
                "ClusterName=mrasweep-test\nSlurmctldHost={host}\nSlurmctldPort={port}\nSlurmdPort={}\n\
                 AuthType=auth/munge\nCredType=cred/munge\nProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\nSchedulerType=sched/builtin\n\
                 JobCompType=jobcomp/none\nAccountingStorageType=accounting_storage/none\nMpiDefault=none\n\
                 SlurmctldPidFile={d}/slurmctld.pid\nSlurmdPidFile={d}/slurmd.pid\nSlurmdSpoolDir={d}/spool\n\
                 StateSaveLocation={d}/state\nSlurmctldLogFile={d}/slurmctld.log\nSlurmdLogFile={d}/slurmd.log\n\
                 SlurmUser=root\nSlurmdUser=root\nReturnToService=2\nMaxArraySize=1000\n\
                 NodeName={host} CPUs={cpus} State=UNKNOWN\nPartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
                port + 1
            ),
        )
        .map_err(|e| e.to_string())?;
        let mut me = Slurm { dir: dir.clone(), conf: conf.clone(), pids };
        for (daemon, pid) in [("slurmctld", "slurmctld.pid"), ("slurmd", "slurmd.pid")] {
            let st = Command::new(daemon)
                .arg("-f")
                .arg(&conf)
                .env("SLURM_CONF", &conf)
                .output()
                .map_err(|e| e.to_string())?;
            if !st.status.success() {
                return Err(format!("{daemon}: {}", String::from_utf8_lossy(&st.stderr)));
            }
            let t0 = Instant::now();
            while !dir.join(pid).exists() && t0.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(100));
            }
            me.pids.extend(std::fs::read_to_string(dir.join(pid)).ok().and_then(|p| p.trim().parse::<u32>().ok()));
        }
        let t0 = Instant::now();
        loop {
            let out = me.cmd("sinfo").args(["-h", "-o", "%T"]).output().map_err(|e| e.to_string())?;
            if String::from_utf8_lossy(&out.stdout).trim() == "idle" {
                return Ok(me);
            }
            if t0.elapsed() > Duration::from_secs(30) {
                let log = std::fs::read_to_string(dir.join("slurmctld.log")).unwrap_or_default();
                return Err(format!(
                    "the node never became idle; slurmctld.log ends: {}",
                    &log[log.len().saturating_sub(600)..]
                ));
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn cmd(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        for pid in self.pids.iter().rev() {
            let _ = Command::new("kill").arg(pid.to_string()).status();
        }
        std::thread::sleep(Duration::from_millis(300));
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// 2 variants × 3 × 2 grid × 2 samples of 0.2 s: 24 instances.
const STUDY: &str = concat!(
    r#"
name = "slurm"
seed = 11
"#,
    crate::short_base!("paper-working", 0.2, 0.05),
    r#"[[variant]]
name = "neuron"
[[variant]]
name = "lpf"
set = { "observer.integrator" = "lpf" }
[[axis]]
param = "tr_ratio"
values = [0.8, 1.0, 1.25]
[[axis]]
param = "u_offset_v"
values = [0.0, 0.5]
[monte_carlo]
n = 2
[[monte_carlo.param]]
param = "machine.r_s_ohm"
dist = "uniform"
min = 0.9
max = 1.1
relative = true
[plot]
x = "tr_ratio"
y = "u_offset_v"
"#
);

fn results(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("results.csv")).unwrap()
}

#[test]
fn the_example_array_script_runs_every_shard_under_slurm() {
    if !have("sbatch") || !have("slurmctld") {
        assert!(std::env::var("REQUIRE_SLURM").is_err(), "REQUIRE_SLURM is set and Slurm is not installed");
        println!(
            "SKIP the Slurm tests: no sbatch/slurmctld (apt-get install slurm-wlm munge); set REQUIRE_SLURM=1 to make this a failure"
        );
        return;
    }
    let slurm = Slurm::up().unwrap_or_else(|e| panic!("bringing up Slurm: {e}"));
    let work = slurm.dir.join("work");
    std::fs::create_dir_all(&work).unwrap();
    let study = work.join("study.toml");
    std::fs::write(&study, STUDY).unwrap();
    let bin = env!("CARGO_BIN_EXE_mrasweep");
    let whole = work.join("whole");
    let st = Command::new(bin).arg("run").arg(&study).args(["--backend", "cpu", "--out"]).arg(&whole).output().unwrap();
    assert!(st.status.success(), "{}", String::from_utf8_lossy(&st.stderr));
    let sbatch = |array: &str, out: &Path| {
        let st = slurm
            .cmd("sbatch")
            .args(["--wait", "--quiet", &format!("--array={array}"), "--cpus-per-task=1"])
            .arg(format!("--output={}/task-%a.log", out.display()))
            .arg(format!("--chdir={}", work.display()))
            .arg(repo().join("examples/slurm-array.sh"))
            .env("STUDY", &study)
            .env("OUT", out)
            .env("MRASWEEP", bin)
            .env("BACKEND", "cpu")
            .output()
            .unwrap();
        std::fs::create_dir_all(out).unwrap();
        st
    };
    let t0 = Instant::now();
    for array in ["0-3", "1-4", "0-6:2", "0-3%2"] {
        let out = work.join(format!("arr-{}", array.replace([':', '%'], "_")));
        std::fs::create_dir_all(&out).unwrap();
        let st = sbatch(array, &out);
        let logs: String = std::fs::read_dir(&out)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".log"))
            .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
            .collect();
        assert!(st.status.success(), "--array={array}: {}\n{logs}", String::from_utf8_lossy(&st.stderr));
        let mut shards: Vec<PathBuf> = std::fs::read_dir(&out)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("shard-"))
            .collect();
        shards.sort();
        assert_eq!(shards.len(), 4, "--array={array}: {shards:?}");
        // one worker thread per task, from the allocation
        for s in &shards {
            let m: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(s.join("manifest.json")).unwrap()).unwrap();
            assert_eq!(m["provenance"]["threads"], 1, "{}", s.display());
            assert_eq!(m["provenance"]["threads_from"], "SLURM_CPUS_PER_TASK");
            assert!(m["provenance"]["cluster"]["SLURM_JOB_ID"].is_string());
            assert!(m["engine"].as_str().unwrap().contains("1 thread"), "{}", m["engine"]);
        }
        let merged = out.join("merged");
        let st = Command::new(bin).arg("merge").args(&shards).arg("--out").arg(&merged).output().unwrap();
        assert!(st.status.success(), "--array={array}: {}", String::from_utf8_lossy(&st.stderr));
        assert_eq!(results(&merged), results(&whole), "--array={array}: merged ≠ unsharded");
    }
    // an irregular list has no certain shard mapping: every task refuses, and merge names what is missing
    let out = work.join("arr-list");
    std::fs::create_dir_all(&out).unwrap();
    let st = sbatch("1,4,9", &out);
    assert!(!st.status.success(), "the tasks of an irregular array must fail");
    let log = std::fs::read_to_string(out.join("task-4.log")).unwrap_or_default();
    assert!(log.contains("not a range") && log.contains("--shard i/N"), "{log}");
    assert!(!out.join("shard-4").exists(), "a refused task creates nothing");
    // a failed task leaves merge refusing with the missing ids
    let partial = work.join("arr-0-3");
    let shards: Vec<PathBuf> = (0..3).map(|i| partial.join(format!("shard-{i}"))).collect();
    let st = Command::new(bin).arg("merge").args(&shards).arg("--out").arg(work.join("partial")).output().unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("missing"));
    println!("Slurm arrays: {:.1} s for five arrays", t0.elapsed().as_secs_f64());
    drop(slurm);
}
