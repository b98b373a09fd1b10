//! Measurement noise on what the plant publishes: real encoders and trackers have it, and an
//! estimator that learns from the measurements must be judged with it.
//!
//! Gaussian, zero mean, with a standard deviation per quantity (`[plant.noise]`): the
//! wrist-centre position `x` the sensor reading measures, and the joint angles `q`. The draws
//! are a pure function of the seed, the tick and the channel (SplitMix64 on the three, then
//! Box-Muller), so the offline simulator, lockstep and the C bridge see the same noise, and a
//! sample taken twice is the same sample. Off by default: with both deviations 0 nothing is
//! added, and every result without noise is unchanged to the bit.

/// The noise of the published measurements (`[plant.noise]`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorNoise {
    /// Standard deviation of each coordinate of the measured wrist centre (m).
    #[serde(default)]
    pub position_m: f64,
    /// Standard deviation of each measured joint angle (rad).
    #[serde(default)]
    pub angle_rad: f64,
    /// Seed of the draws.
    #[serde(default)]
    pub seed: u64,
}

impl SensorNoise {
    /// No noise.
    pub const OFF: Self = Self { position_m: 0.0, angle_rad: 0.0, seed: 0 };

    /// The draws for tick `tick`: the position's three, then the angles' three (each already
    /// scaled by its deviation; zero where the deviation is zero).
    pub fn at(&self, tick: u64) -> ([f64; 3], [f64; 3]) {
        let draw = |channel: u64, sigma: f64| {
            if sigma == 0.0 { 0.0 } else { sigma * gaussian(self.seed, tick, channel) }
        };
        (
            core::array::from_fn(|k| draw(k as u64, self.position_m)),
            core::array::from_fn(|k| draw(3 + k as u64, self.angle_rad)),
        )
    }
}

/// SplitMix64's finaliser: a well-mixed 64-bit hash.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform number in (0, 1) from 53 bits of a hash.
fn uniform(h: u64) -> f64 {
    ((h >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

/// A standard normal draw for (seed, tick, channel), by Box-Muller.
fn gaussian(seed: u64, tick: u64, channel: u64) -> f64 {
    let key = mix(seed ^ mix(tick.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ mix(channel.wrapping_add(1))));
    let (u1, u2) = (uniform(mix(key)), uniform(mix(key ^ 0x5851_f42d_4c95_7f2d)));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_draws_have_the_deviation_asked_for_and_no_bias() {
        let noise = SensorNoise { position_m: 1e-4, angle_rad: 0.0, seed: 7 };
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for tick in 0..n {
            let (x, q) = noise.at(tick);
            assert_eq!(q, [0.0; 3], "no angle noise asked for");
            for v in x {
                sum += v;
                sum2 += v * v;
            }
        }
        let count = 3.0 * n as f64;
        let mean = sum / count;
        let sd = (sum2 / count - mean * mean).sqrt();
        // The standard error of the mean is 1e-4 / sqrt(6e5) = 1.3e-7; of the deviation, 0.1 %.
        assert!(mean.abs() < 6e-7, "mean {mean}");
        assert!((sd / 1e-4 - 1.0).abs() < 0.005, "deviation {sd}");
    }

    #[test]
    fn the_same_tick_gives_the_same_draw_and_the_channels_differ() {
        let noise = SensorNoise { position_m: 1.0, angle_rad: 1.0, seed: 3 };
        assert_eq!(noise.at(42), noise.at(42));
        let (x, q) = noise.at(42);
        assert!(x[0] != x[1] && x[1] != x[2] && x[0] != q[0]);
        assert_ne!(noise.at(42), SensorNoise { seed: 4, ..noise }.at(42));
        assert_eq!(SensorNoise::OFF.at(42), ([0.0; 3], [0.0; 3]));
    }
}
