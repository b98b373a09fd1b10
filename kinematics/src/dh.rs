//! Denavit-Hartenberg parameters of the PUMA 560 arm, and the (possibly wrong) geometry a
//! model is built from.

use crate::error::{KinematicsError, check_finite};
use crate::math::sin_cos;
use core::f64::consts::FRAC_PI_2;
use nalgebra::Matrix4;

/// One link in standard DH form: `A = Rz(q) Tz(d) Tx(a) Rx(alpha)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhLink {
    /// Link length `a` (m).
    pub a_m: f64,
    /// Link offset `d` (m).
    pub d_m: f64,
    /// Link twist `alpha` (rad).
    pub alpha_rad: f64,
}

/// The first three links of the PUMA 560 and the wrist-centre offset of link 4, exactly as in
/// `params/puma560_params.json`, except `d1 = 0` (base frame at the shoulder; the pedestal
/// is [`PEDESTAL_M`]). A test checks these against the file.
pub const PUMA560_DH: [DhLink; 3] = [
    DhLink { a_m: 0.0, d_m: 0.0, alpha_rad: FRAC_PI_2 },
    DhLink { a_m: 0.4318, d_m: 0.0, alpha_rad: 0.0 },
    DhLink { a_m: 0.0203, d_m: 0.15005, alpha_rad: -FRAC_PI_2 },
];

/// Pedestal height (m): the file's `d1`, from the mounting surface to the shoulder axis.
/// Add it to a task-space `z` of this crate to get a height above the mounting surface.
pub const PEDESTAL_M: f64 = 0.67183;

/// Homogeneous transform of one standard DH link at joint angle `q_rad`.
pub fn dh_transform(link: &DhLink, q_rad: f64) -> Matrix4<f64> {
    let (s, c) = sin_cos(q_rad);
    let (sa, ca) = sin_cos(link.alpha_rad);
    Matrix4::new(
        c,
        -s * ca,
        s * sa,
        link.a_m * c, //
        s,
        c * ca,
        -c * sa,
        link.a_m * s, //
        0.0,
        sa,
        ca,
        link.d_m, //
        0.0,
        0.0,
        0.0,
        1.0,
    )
}

/// The four lengths that shape the PUMA's position kinematics. The twists and the zero
/// lengths (`a1`, `d1`, `d2`) are structural and fixed; these four are what a calibration
/// can get wrong, and what the paper's "50 % uncertainty" scales.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmGeometry {
    /// Upper-arm length `a2` (m).
    pub a2_m: f64,
    /// Elbow offset `a3` (m).
    pub a3_m: f64,
    /// Shoulder offset `d3` (m).
    pub d3_m: f64,
    /// Forearm length `d4`, elbow to wrist centre (m).
    pub d4_m: f64,
}

/// Multipliers on the four DH lengths of [`ArmGeometry`]. `1.0` everywhere is the true robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LengthFactors {
    /// Factor on `a2`.
    pub a2: f64,
    /// Factor on `a3`.
    pub a3: f64,
    /// Factor on `d3`.
    pub d3: f64,
    /// Factor on `d4`.
    pub d4: f64,
}

impl LengthFactors {
    /// The same factor on every length: `uniform(1.5)` is the paper's "50 % uncertainty".
    pub const fn uniform(f: f64) -> Self {
        Self { a2: f, a3: f, d3: f, d4: f }
    }

    /// The factors as an array, in the order `a2, a3, d3, d4`.
    pub const fn to_array(self) -> [f64; 4] {
        [self.a2, self.a3, self.d3, self.d4]
    }

    /// Factors from an array in the order `a2, a3, d3, d4`.
    pub const fn from_array(f: [f64; 4]) -> Self {
        Self { a2: f[0], a3: f[1], d3: f[2], d4: f[3] }
    }
}

impl Default for LengthFactors {
    fn default() -> Self {
        Self::uniform(1.0)
    }
}

impl ArmGeometry {
    /// The true PUMA 560.
    pub const PUMA560: Self =
        Self { a2_m: PUMA560_DH[1].a_m, a3_m: PUMA560_DH[2].a_m, d3_m: PUMA560_DH[2].d_m, d4_m: 0.4318 };

    /// This geometry with every length multiplied by its factor: the controller's wrong model.
    pub fn scaled(&self, f: LengthFactors) -> Result<Self, KinematicsError> {
        const NAMES: [&str; 4] = ["a2", "a3", "d3", "d4"];
        for (name, value) in NAMES.into_iter().zip(f.to_array()) {
            if !(value.is_finite() && value > 0.0) {
                return Err(KinematicsError::BadFactor { name, value });
            }
        }
        Ok(Self {
            a2_m: self.a2_m * f.a2,
            a3_m: self.a3_m * f.a3,
            d3_m: self.d3_m * f.d3,
            d4_m: self.d4_m * f.d4,
        })
    }

    /// The three DH links of this geometry (for generic chain computations and checks).
    pub fn dh_links(&self) -> [DhLink; 3] {
        let mut links = PUMA560_DH;
        links[1].a_m = self.a2_m;
        links[2].a_m = self.a3_m;
        links[2].d_m = self.d3_m;
        links
    }

    /// Wrist-centre position by the generic DH chain product `A1 A2 A3 [0, 0, d4, 1]`.
    /// Slower than [`ArmGeometry::forward`]; it exists to check the closed form.
    pub fn forward_by_chain(&self, q: &crate::Vector3) -> Result<crate::Vector3, KinematicsError> {
        check_finite("q", q.as_slice())?;
        let links = self.dh_links();
        let t = dh_transform(&links[0], q[0]) * dh_transform(&links[1], q[1]) * dh_transform(&links[2], q[2]);
        let p = t * nalgebra::Vector4::new(0.0, 0.0, self.d4_m, 1.0);
        Ok(crate::Vector3::new(p.x, p.y, p.z))
    }
}
