//! The physical amplitude model against analytic far-field formulas: the radiation pattern of a
//! double couple and of a tensile crack (Aki & Richards 2002, eq. 4.29 and 4.5), the peak
//! velocity of the raised-cosine source against a numerical derivative, spreading and
//! attenuation with distance, the sensor's orientation, clipping and the record threshold.

use demae::sensors::travel::{PhysicalAmplitude, RMS_DC_P_RADIATION};
use demae::sensors::{
    synthesize_hits, LocateConfig, Locator, SensorArray, SourceEvent, Specimen, SynthConfig,
    VelocityModel,
};
use nalgebra::{Matrix3, Vector3};

const VP: f64 = 3000.0;

fn event(tensor: Matrix3<f64>, at: Vector3<f64>) -> SourceEvent {
    let mut e = SourceEvent::new(1, 0.0, at, 1.0);
    e.tensor = Some(tensor);
    e.duration_s = 3e-6;
    e
}

fn unit(theta: f64, phi: f64) -> Vector3<f64> {
    Vector3::new(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

/// A double couple with fault normal z and slip x, M = M0 (x zᵀ + z xᵀ): its P radiation toward
/// (θ, φ) is M0 sin 2θ cos φ (Aki & Richards eq. 4.33), nodal on the planes x = 0 and z = 0.
/// A tensile crack of area A opening by u along z in a solid of Lamé λ, μ: M = uA(λI + 2μ zzᵀ),
/// radiation uA(λ + 2μ cos²θ), never nodal, largest along the opening. 1e-12 relative: a
/// 3×3 quadratic form in floats.
#[test]
fn radiation_patterns_of_a_double_couple_and_a_tensile_crack() {
    let amp = PhysicalAmplitude::default();
    let m0 = 2.5;
    let dc = Matrix3::new(0.0, 0.0, m0, 0.0, 0.0, 0.0, m0, 0.0, 0.0);
    let (lambda, mu, ua) = (8e9, 9e9, 1e-12);
    let tc = Matrix3::from_diagonal(&Vector3::new(lambda, lambda, lambda + 2.0 * mu)) * ua;
    let o = Vector3::zeros();
    for theta in [0.0, 0.3, 0.8, 1.2, 1.5, 2.4, 3.1] {
        for phi in [0.0, 0.5, 1.6, 2.0, 3.0, 4.0] {
            let g = unit(theta, phi);
            let at = g * 0.04;
            let p = amp.parts(&event(dc, o), &at, &g, VP);
            let want = m0 * (2.0 * theta).sin() * phi.cos();
            assert!(
                (p.radiation_nm - want).abs() <= 1e-12 * m0,
                "θ {theta} φ {phi}"
            );
            let p = amp.parts(&event(tc, o), &at, &g, VP);
            let want = ua * (lambda + 2.0 * mu * theta.cos().powi(2));
            assert!((p.radiation_nm - want).abs() <= 1e-12 * want);
        }
    }
    // nodal plane of the double couple: no signal at all
    let at = Vector3::new(0.0, 0.03, 0.0);
    let p = amp.parts(&event(dc, o), &at, &Vector3::y(), VP);
    assert_eq!(p.radiation_nm, 0.0);
    assert_eq!(p.db, f64::NEG_INFINITY);
    // without a tensor: the double couple's rms radiation sqrt(4/15) M0
    let mut e = SourceEvent::new(2, 0.0, o, m0);
    e.duration_s = 3e-6;
    let p = amp.parts(&e, &at, &Vector3::y(), VP);
    assert!((p.radiation_nm - (4.0f64 / 15.0).sqrt() * m0).abs() < 1e-15);
    assert!((RMS_DC_P_RADIATION - (4.0f64 / 15.0).sqrt()).abs() < 1e-16);
}

/// The peak particle velocity π|R|/(8ρvp³rτ²) is the maximum of d/dt of the far-field
/// displacement R Ṡ(t)/(4πρvp³r), S the raised cosine over τ, taken numerically (central
/// differences on 20,001 samples: truncation error ~(π/N)² ~ 1e-8 relative; allowed 1e-6).
/// Spreading: with no attenuation (Q huge) doubling r costs 20 log10 2 dB; attenuation adds
/// 20 log10(e) π f Δr/(Q vp), f = 1/τ. 1e-9 dB: logarithms of products.
#[test]
fn peak_velocity_spreading_and_attenuation() {
    let lossless = PhysicalAmplitude {
        quality_factor: 1e300,
        full_scale_v: 1e12,
        ..Default::default()
    };
    let m0 = 1e-3;
    let dc = Matrix3::new(0.0, 0.0, m0, 0.0, 0.0, 0.0, m0, 0.0, 0.0);
    let ev = event(dc, Vector3::zeros());
    let g = unit(0.8, 0.0);
    let r = 0.03;
    let p = lossless.parts(&ev, &(g * r), &g, VP);
    let (rho, tau) = (lossless.density_kg_m3, ev.duration_s);
    let rad = p.radiation_nm;
    let u = |t: f64| {
        let sdot = std::f64::consts::PI / (2.0 * tau) * (std::f64::consts::PI * t / tau).sin();
        rad * sdot / (4.0 * std::f64::consts::PI * rho * VP.powi(3) * r)
    };
    let n = 20_000;
    let h = tau / n as f64;
    let vmax = (1..n)
        .map(|k| ((u((k + 1) as f64 * h) - u((k - 1) as f64 * h)) / (2.0 * h)).abs())
        .fold(0.0, f64::max);
    assert!(
        (p.velocity_m_s - vmax).abs() < 1e-6 * vmax,
        "{} vs {vmax}",
        p.velocity_m_s
    );
    // volts = sensitivity · v · |γ·n| with the sensor facing the source
    let db = 20.0 * (10f64.powf(lossless.sensitivity_db / 20.0) * vmax / 1e-6).log10();
    assert!((p.db - db).abs() < 1e-6);

    let far = lossless.parts(&ev, &(g * 2.0 * r), &g, VP);
    assert!((p.db - far.db - 20.0 * 2f64.log10()).abs() < 1e-9);
    let lossy = PhysicalAmplitude {
        full_scale_v: 1e12,
        ..Default::default()
    };
    let near = lossy.parts(&ev, &(g * r), &g, VP);
    let far = lossy.parts(&ev, &(g * 2.0 * r), &g, VP);
    let extra = 20.0 * std::f64::consts::LOG10_E * std::f64::consts::PI * r
        / (tau * lossy.quality_factor * VP);
    assert!((near.db - far.db - 20.0 * 2f64.log10() - extra).abs() < 1e-9);
}

/// The sensor sees the motion along its face normal: a sensor turned by θ from the ray records
/// 20 log10 cos θ dB less, one at right angles nothing. Clipping: the default system (10 V
/// behind 40 dB) tops out at 100 dB and says it clipped.
#[test]
fn sensor_orientation_and_clipping() {
    let amp = PhysicalAmplitude {
        full_scale_v: 1e12,
        ..Default::default()
    };
    let dc = Matrix3::new(0.0, 0.0, 1e-4, 0.0, 0.0, 0.0, 1e-4, 0.0, 0.0);
    let ev = event(dc, Vector3::zeros());
    let g = unit(0.8, 0.0);
    let at = g * 0.03;
    let facing = amp.parts(&ev, &at, &g, VP);
    let side = g.cross(&Vector3::y()).normalize();
    for t in [0.2f64, 0.6, 1.0, 1.4] {
        let n = g * t.cos() + side * t.sin();
        let p = amp.parts(&ev, &at, &n, VP);
        assert!((facing.db - p.db + 20.0 * t.cos().log10()).abs() < 1e-9);
    }
    // at right angles: |γ·n| is rounding (~1e-17), i.e. > 200 dB below the facing sensor
    let p = amp.parts(&ev, &at, &side, VP);
    assert!(p.incidence < 1e-15 && p.db < facing.db - 200.0, "{p:?}");
    let sys = PhysicalAmplitude::default();
    assert!((sys.full_scale_db() - 100.0).abs() < 1e-12);
    let big = event(dc * 1e6, Vector3::zeros());
    let p = sys.parts(&big, &at, &g, VP);
    assert!(p.clipped && p.db == 100.0);
    assert!(!sys.parts(&ev, &at, &g, VP).clipped);
}

/// The record threshold: a source below the array's centre with a moment chosen so that its
/// amplitude at the nearest sensors is above 40 dB and at the far ones below is recorded by
/// exactly the near ones; a source too weak for any sensor is not located.
#[test]
fn sensors_record_what_reaches_their_threshold() {
    let array = SensorArray::paper_six();
    let amp = PhysicalAmplitude::default();
    let cfg = SynthConfig {
        velocity: VelocityModel::Constant { vp_m_s: VP },
        amplitude: amp,
        pick_sigma_s: 0.0,
        seed: 1,
    };
    let x = Vector3::new(0.0, 0.0, 0.02);
    let mut ev = SourceEvent::new(1, 0.0, x, 1.0);
    ev.duration_s = 3e-6;
    // the amplitude at each sensor for M0 = 1, then scale M0 so that 40 dB falls between the
    // 4th and 5th strongest
    let mut db: Vec<f64> = array
        .sensors
        .iter()
        .map(|s| amp.parts(&ev, &s.position, &s.normal, VP).unclipped_db)
        .collect();
    db.sort_by(|a, b| b.total_cmp(a));
    assert!(db[3] - db[4] > 1.0, "{db:?}");
    let mid = 0.5 * (db[3] + db[4]);
    ev.m0 = 10f64.powf((40.0 - mid) / 20.0);
    let hits = synthesize_hits(std::slice::from_ref(&ev), &array, &cfg).unwrap();
    assert_eq!(hits.iter().filter(|h| h.recorded).count(), 4);
    for h in &hits {
        assert_eq!(h.recorded, h.amplitude_db.unwrap() >= 40.0);
    }
    ev.m0 *= 1e-4;
    let hits = synthesize_hits(std::slice::from_ref(&ev), &array, &cfg).unwrap();
    assert!(hits.iter().all(|h| !h.recorded));
    let loc = Locator::new(LocateConfig::new(VP, Specimen::PAPER)).unwrap();
    assert_eq!(
        loc.locate_hits(&hits, &array).failure,
        Some(demae::sensors::Failure::TooFewHits)
    );
}
