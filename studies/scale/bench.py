#!/usr/bin/env python3
"""Host cost of a study, per instance, at several sizes: `studies/scale/bench.py [--bin B] [--backend cpu] K...`

For each K it writes a study of 2^K instances (paper-working, 0.05 s, immediate start, a grid of
tr_ratio × u_offset_v), runs `mrasweep run --force --json` into a fresh folder under /tmp, and prints
the stage times per instance (plan = reading and validating the study and choosing the engine,
expand, simulate, write, figures), the wall time against 1.3 × simulate + 2 s, the peak RSS, the
results files' mode and the finished folder's size against its results. A second run into the
folder while the first holds it must be refused within a second (printed as `lock`).
"""
import argparse, json, os, shutil, subprocess, sys, time

STUDY = """name = "scale-{k}"
seed = 1
[base]
preset = "paper-working"
set = {{ "sim.t_end_s" = 0.05, "metrics.ss_window_s" = 0.01, "metrics.startup_s" = 0.0, "scenario.speed_changes" = [], "scenario.load_changes" = [], "controller.start" = "immediate" }}
[[axis]]
param = "tr_ratio"
linspace = [0.8, 1.25, {a}]
[[axis]]
param = "u_offset_v"
linspace = [0.0, 1.0, {b}]
"""


def folder_bytes(d):
    return sum(os.path.getsize(os.path.join(r, f)) for r, _, fs in os.walk(d) for f in fs)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="target/release/mrasweep")
    ap.add_argument("--backend", default="cpu")
    ap.add_argument("--batch-size", default=None)
    ap.add_argument("--keep", action="store_true", help="keep the run folders")
    ap.add_argument("--no-lock-check", action="store_true", help="no second run (a build without the folder lock)")
    ap.add_argument("k", type=int, nargs="+")
    a = ap.parse_args()
    print(f"{'2^k':>5} {'plan':>7} {'expand':>7} {'simulate':>8} {'write':>7} {'figures':>7} {'wall':>7}  (µs/instance)"
          f"  {'wall s':>7} {'≤1.3·sim+2':>10} {'RSS MB':>7} {'mode':>5} {'folder/results':>14} lock")
    for k in a.k:
        n = 1 << k
        root = f"/tmp/mrasweep-scale-{k}"
        shutil.rmtree(root, ignore_errors=True)
        os.makedirs(root)
        study = os.path.join(root, "study.toml")
        with open(study, "w") as f:
            f.write(STUDY.format(k=k, a=1 << (k // 2), b=1 << (k - k // 2)))
        out = os.path.join(root, "out")
        cmd = ["/usr/bin/time", "-f", "%M", a.bin, "run", study, "--backend", a.backend, "--force", "--json",
               "--progress", "none", "--out", out]
        if a.batch_size:
            cmd += ["--batch-size", a.batch_size]
        t0 = time.time()
        first = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ, LC_ALL="C"))
        # a second run into the held folder, once the first has taken it
        lock = "-"
        for _ in range(0 if a.no_lock_check else 6000):
            if os.path.exists(os.path.join(out, "manifest.json")):
                t1 = time.time()
                st = subprocess.run([a.bin, "run", study, "--backend", "cpu", "--force", "--out", out],
                                    capture_output=True, text=True)
                lock = f"exit {st.returncode} in {time.time() - t1:.2f} s"
                break
            if first.poll() is not None:
                break
            time.sleep(0.05)
        stdout, stderr = first.communicate()
        wall = time.time() - t0
        if first.returncode != 0:
            sys.exit(f"2^{k}: exit {first.returncode}: {stderr[-2000:]}")
        rss_mb = int(stderr.strip().splitlines()[-1]) / 1024
        t = json.loads(stdout)["timings"]
        per = lambda s: 1e6 * s / n
        results = sum(os.path.getsize(os.path.join(out, f)) for f in ("results.csv", "results.parquet"))
        mode = oct(os.stat(os.path.join(out, "results.csv")).st_mode & 0o777)[2:]
        bound = 1.3 * t["simulate_s"] + 2
        print(f"{k:>5} {per(t.get('plan_s', 0)):7.2f} {per(t['expand_s']):7.2f} {per(t['simulate_s']):8.2f} "
              f"{per(t['write_s']):7.2f} {per(t['figures_s']):7.2f} {per(wall):7.2f}  {'':12}  {wall:7.2f} {bound:10.2f} "
              f"{rss_mb:7.0f} {mode:>5} {folder_bytes(out) / results:14.2f} {lock}", flush=True)
        if not a.keep:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
