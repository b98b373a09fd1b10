//! Inertial and drive parameters of the PUMA 560, exactly as in `params/puma560_params.json`
//! (Armstrong, Khatib and Burdick 1986 with Corke and Armstrong-Helouvry 1994). A test checks
//! every number against the file.
//!
//! The wrist is locked at `q4 = q5 = q6 = 0` and rides on link 3: link 3 here is the file's
//! `three_joint_equivalent_wrist_locked` body (links 3 to 6 lumped).

use std::f64::consts::FRAC_PI_4;

/// Mass properties of one link, in its own DH frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkInertia {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the link frame (m).
    pub com_m: [f64; 3],
    /// Inertia about the centre of mass, in link-frame axes (kg m^2), row-major.
    pub inertia_kgm2: [[f64; 3]; 3],
}

impl LinkInertia {
    /// This link carrying a point mass `mass_kg` at `at_m` (link frame): the mass, centre of
    /// mass and inertia about it of the two together (the parallel-axis theorem). A mass of 0
    /// leaves the link as it is, to the bit.
    pub fn with_point_mass(&self, mass_kg: f64, at_m: [f64; 3]) -> Self {
        if mass_kg == 0.0 {
            return *self;
        }
        let total = self.mass_kg + mass_kg;
        let com: [f64; 3] =
            core::array::from_fn(|k| (self.mass_kg * self.com_m[k] + mass_kg * at_m[k]) / total);
        // m (|d|^2 E - d d^T) of a mass m at d from the new centre of mass.
        let shift = |m: f64, p: [f64; 3]| {
            let d: [f64; 3] = core::array::from_fn(|k| p[k] - com[k]);
            let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            move |r: usize, c: usize| m * (if r == c { dd } else { 0.0 } - d[r] * d[c])
        };
        let (link, point) = (shift(self.mass_kg, self.com_m), shift(mass_kg, at_m));
        Self {
            mass_kg: total,
            com_m: com,
            inertia_kgm2: core::array::from_fn(|r| {
                core::array::from_fn(|c| self.inertia_kgm2[r][c] + link(r, c) + point(r, c))
            }),
        }
    }
}

/// The PUMA 560's rated payload at the wrist (kg).
pub const RATED_PAYLOAD_KG: f64 = 2.5;

/// Gear and motor-side friction of one joint's drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveTrain {
    /// Gear ratio `G`, motor angle over joint angle. Negative for joints 1 and 3: a positive
    /// motor turn moves the joint negative.
    pub gear_ratio: f64,
    /// Rotor inertia, motor side (kg m^2).
    pub rotor_inertia_kgm2: f64,
    /// Viscous friction, motor side (N m s / rad).
    pub viscous_nms_per_rad: f64,
    /// Coulomb friction when the joint moves positive, motor side (N m, > 0).
    pub coulomb_plus_nm: f64,
    /// Coulomb friction when the joint moves negative, motor side (N m, < 0).
    pub coulomb_minus_nm: f64,
}

/// The three links: waist (only `I_yy` is known; its mass does not enter the first three
/// torques), shoulder, and the lumped elbow-plus-wrist.
pub const LINKS: [LinkInertia; 3] = [
    LinkInertia {
        mass_kg: 0.0,
        com_m: [0.0, 0.0, 0.0],
        inertia_kgm2: [[0.0, 0.0, 0.0], [0.0, 0.35, 0.0], [0.0, 0.0, 0.0]],
    },
    LinkInertia {
        mass_kg: 17.4,
        com_m: [-0.3638, 0.006, 0.2275],
        inertia_kgm2: [[0.13, 0.0, 0.0], [0.0, 0.524, 0.0], [0.0, 0.0, 0.539]],
    },
    LinkInertia {
        mass_kg: 6.05,
        com_m: [-0.016105785123966942, -0.011186776859504132, 0.147803305785124],
        inertia_kgm2: [
            [0.2091942588760331, -0.0002838644628099174, -0.007581154115702479],
            [-0.0002838644628099174, 0.22950577623140497, -0.005265727735537191],
            [-0.007581154115702479, -0.005265727735537191, 0.01474585123966942],
        ],
    },
];

/// The three drives.
pub const DRIVES: [DriveTrain; 3] = [
    DriveTrain {
        gear_ratio: -62.6111,
        rotor_inertia_kgm2: 0.0002,
        viscous_nms_per_rad: 0.00148,
        coulomb_plus_nm: 0.395,
        coulomb_minus_nm: -0.435,
    },
    DriveTrain {
        gear_ratio: 107.815,
        rotor_inertia_kgm2: 0.0002,
        viscous_nms_per_rad: 0.000817,
        coulomb_plus_nm: 0.126,
        coulomb_minus_nm: -0.071,
    },
    DriveTrain {
        gear_ratio: -53.7063,
        rotor_inertia_kgm2: 0.0002,
        viscous_nms_per_rad: 0.00138,
        coulomb_plus_nm: 0.132,
        coulomb_minus_nm: -0.105,
    },
];

/// Joint-angle limits (rad), `[low, high]` per joint (Wang and Chen 1991, via the toolbox).
pub const JOINT_LIMITS_RAD: [[f64; 2]; 3] =
    [[-2.792526803190927, 2.792526803190927], [-FRAC_PI_4, 5.0 * FRAC_PI_4], [-5.0 * FRAC_PI_4, FRAC_PI_4]];

/// Gravitational acceleration in the base frame (m/s^2): `z` is up.
pub const GRAVITY_M_S2: [f64; 3] = [0.0, 0.0, -9.81];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_number_matches_the_parameter_file() {
        let text = include_str!("../../params/puma560_params.json");
        let json: serde_json::Value = serde_json::from_str(text).unwrap();
        let f = |v: &serde_json::Value| v.as_f64().unwrap();
        let links = &json["links"];
        for j in 0..3 {
            let l = &links[j];
            if j < 2 {
                assert_eq!(LINKS[j].mass_kg, f(&l["mass_kg"]));
                for k in 0..3 {
                    assert_eq!(LINKS[j].com_m[k], f(&l["r_com_m"][k]));
                    for m in 0..3 {
                        assert_eq!(LINKS[j].inertia_kgm2[k][m], f(&l["I_com_kgm2"][k][m]));
                    }
                }
            }
            let d = &DRIVES[j];
            assert_eq!(d.gear_ratio, f(&l["G_gear_ratio"]));
            assert_eq!(d.rotor_inertia_kgm2, f(&l["Jm_kgm2_motor_side"]));
            assert_eq!(d.viscous_nms_per_rad, f(&l["B_Nms_per_rad_motor_side"]));
            assert_eq!(d.coulomb_plus_nm, f(&l["Tc_Nm_motor_side"]["Tc_plus_used_when_qd_gt_0"]));
            assert_eq!(d.coulomb_minus_nm, f(&l["Tc_Nm_motor_side"]["Tc_minus_used_when_qd_lt_0"]));
            assert_eq!(JOINT_LIMITS_RAD[j][0], f(&l["qlim_rad"][0]));
            assert_eq!(JOINT_LIMITS_RAD[j][1], f(&l["qlim_rad"][1]));
        }
        let lumped = &json["three_joint_equivalent_wrist_locked"];
        assert_eq!(LINKS[2].mass_kg, f(&lumped["link3_mass_kg"]));
        for k in 0..3 {
            assert_eq!(LINKS[2].com_m[k], f(&lumped["link3_r_com_m_frame3"][k]));
            for m in 0..3 {
                assert_eq!(LINKS[2].inertia_kgm2[k][m], f(&lumped["link3_I_com_kgm2_frame3_axes"][k][m]));
            }
            assert_eq!(GRAVITY_M_S2[k], f(&json["gravity_m_s2"][k]));
        }
    }
}
