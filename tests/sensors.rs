//! Sensors: the noise generator's determinism and statistics, and the Clarke transform of offsets.

use mrasweep::model::Vec2;
use mrasweep::model::sensors::{Sensors, clarke, gauss_pair, ln_uniform, noise_words, pcg_hash, unit_phasor};
use mrasweep::params::Sensors as SensorConfig;

#[test]
fn pcg_hash_matches_the_published_reference_values() {
    // PCG hash of Jarzynski & Olano (JCGT 2020); values from an independent Python transcription.
    assert_eq!(pcg_hash(0), 129708002);
    assert_eq!(pcg_hash(1), 2831084092);
}

#[test]
fn noise_is_a_function_of_seed_instance_and_step_only() {
    assert_eq!(noise_words(7, 3, 1000, 0), noise_words(7, 3, 1000, 0));
    assert_ne!(noise_words(7, 3, 1000, 0), noise_words(7, 4, 1000, 0));
    assert_ne!(noise_words(7, 3, 1000, 0), noise_words(8, 3, 1000, 0));
    assert_ne!(noise_words(7, 3, 1000, 0), noise_words(7, 3, 1001, 0));
    assert_ne!(noise_words(7, 3, 1000, 0), noise_words(7, 3, 1000, 1));
}

#[test]
fn gaussian_noise_has_zero_mean_unit_variance_and_no_correlation() {
    let n = 200_000u32;
    let (mut m, mut v, mut c) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let g = gauss_pair::<f64>(42, 5, k, 0);
        m += g.a + g.b;
        v += g.a * g.a + g.b * g.b;
        c += g.a * g.b;
    }
    let nn = 2.0 * n as f64;
    let (mean, var, corr) = (m / nn, v / nn, c / n as f64);
    // 5σ bounds of the estimators for 400k samples
    assert!(mean.abs() < 5.0 / nn.sqrt(), "mean {mean}");
    assert!((var - 1.0).abs() < 5.0 * (2.0 / nn).sqrt(), "variance {var}");
    assert!(corr.abs() < 5.0 / (n as f64).sqrt(), "α–β correlation {corr}");
}

/// Words spread over the whole range, with the edges of each bit field.
fn sample_words() -> impl Iterator<Item = u32> {
    (0..=u32::MAX / 4099).map(|i| i * 4099).chain([0, 255, 256, u32::MAX, 0x3FFF_FFFF, 0x4000_0000, 0x8000_003F])
}

#[test]
fn ln_uniform_equals_the_library_logarithm() {
    for w in sample_words() {
        let u = ((w >> 8) + 1) as f64 / 16777216.0;
        let exact = u.ln();
        let e64 = (ln_uniform::<f64>(w) - exact).abs();
        let e32 = (ln_uniform::<f32>(w) as f64 - exact).abs();
        assert!(e64 < 1e-7, "w = {w:#x}: f64 error {e64:e}");
        assert!(e32 < 4e-6, "w = {w:#x}: f32 error {e32:e}");
    }
}

#[test]
fn unit_phasor_equals_the_library_cosine_and_sine() {
    for w in sample_words() {
        let t = ((w >> 6) & 0x00FF_FFFF) as f64 / 16777216.0;
        let theta = std::f64::consts::FRAC_PI_2 * ((w >> 30) as f64 + t);
        for (v, tol) in [
            (unit_phasor::<f64>(w), 1e-7),
            (
                {
                    let p = unit_phasor::<f32>(w);
                    Vec2::new(p.a as f64, p.b as f64)
                },
                1e-6,
            ),
        ] {
            let e = (v.a - theta.cos()).abs().max((v.b - theta.sin()).abs());
            assert!(e < tol, "w = {w:#x}, θ = {theta}: error {e:e}");
        }
    }
}

#[test]
fn f32_noise_draws_the_same_numbers_as_f64() {
    for k in 0..1000 {
        let a = gauss_pair::<f64>(1, 2, k, 1);
        let b = gauss_pair::<f32>(1, 2, k, 1);
        assert!((a.a - b.a as f64).abs() < 1e-4 && (a.b - b.b as f64).abs() < 1e-4, "step {k}: {a:?} vs {b:?}");
    }
}

#[test]
fn common_mode_phase_offset_vanishes_in_clarke() {
    let c = clarke(0.5f64, 0.5, 0.5);
    assert!(c.a.abs() < 1e-15 && c.b.abs() < 1e-15, "{c:?}");
    // a-phase offset alone: α gets 2/3 of it, β nothing
    let c = clarke(0.3f64, 0.0, 0.0);
    assert!((c.a - 0.2).abs() < 1e-15 && c.b.abs() < 1e-15, "{c:?}");
}

#[test]
fn measurement_applies_gain_and_offsets() {
    let cfg = SensorConfig {
        u_offset_alpha_v: 0.5,
        u_offset_beta_v: -0.25,
        u_offset_b_v: 0.3,
        u_gain_error: 0.02,
        i_offset_alpha_a: 0.01,
        ..SensorConfig::default()
    };
    let s = Sensors::<f64>::new(&cfg, 1, 0);
    let u = s.measure_voltage(Vec2::new(100.0, 50.0), 0);
    let b_off = clarke(0.0, 0.3, 0.0);
    assert!((u.a - (102.0 + 0.5 + b_off.a)).abs() < 1e-12, "{u:?}");
    assert!((u.b - (51.0 - 0.25 + b_off.b)).abs() < 1e-12, "{u:?}");
    let i = s.measure_current(Vec2::new(1.0, 2.0), 0);
    assert!((i.a - 1.01).abs() < 1e-12 && (i.b - 2.0).abs() < 1e-12, "{i:?}");
}
