//! Measurement noise reaches what the plant publishes, never the arm itself.

use kinematics::Vector3;
use plant::noise::SensorNoise;
use plant::{Plant, PlantConfig};

fn run(noise: SensorNoise) -> Vec<plant::PlantSample> {
    let config = PlantConfig { noise, ..PlantConfig::puma560_voltage(Vector3::new(0.1, 0.8, 0.6)) };
    let mut p = Plant::new(config).unwrap();
    (0..500).map(|_| p.tick(&Vector3::new(2.0, 10.0, 1.0)).unwrap()).collect()
}

#[test]
fn noise_is_in_the_measurements_and_not_in_the_motion() {
    let quiet = run(SensorNoise::OFF);
    assert!(quiet.iter().all(|s| s.x_measured == s.x && s.q_measured == s.q), "off: the bits themselves");
    let noisy = run(SensorNoise { position_m: 1e-4, angle_rad: 1e-5, seed: 9 });
    for (a, b) in quiet.iter().zip(&noisy) {
        // The arm moves exactly as without noise: the noise is on the sensors only.
        assert_eq!((a.q, a.qd, a.x), (b.q, b.qd, b.x));
    }
    let dx: Vec<f64> =
        noisy.iter().flat_map(|s| (s.x_measured - s.x).iter().copied().collect::<Vec<_>>()).collect();
    let sd = (dx.iter().map(|d| d * d).sum::<f64>() / dx.len() as f64).sqrt();
    assert!((sd / 1e-4 - 1.0).abs() < 0.1, "position noise sd {sd}");
    assert!(noisy.iter().all(|s| (s.q_measured - s.q).norm() < 1e-4 && s.q_measured != s.q));
}

#[test]
fn an_out_of_range_noise_is_refused_naming_the_key() {
    let config = PlantConfig {
        noise: SensorNoise { position_m: -1.0, ..SensorNoise::OFF },
        ..PlantConfig::puma560_voltage(Vector3::new(0.1, 0.8, 0.6))
    };
    let e = Plant::new(config).unwrap_err().to_string();
    assert!(e.contains("noise.position_m"), "{e}");
}
