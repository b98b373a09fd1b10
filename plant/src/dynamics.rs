//! Rigid-body dynamics of the first three joints, with the drives reflected to the joints:
//!
//! ```text
//! (M(q) + diag(G^2 Jm)) qdd + C(q, qd) qd + g(q) = tau + tau_friction(qd)
//! ```
//!
//! Inverse dynamics by the recursive Newton-Euler algorithm in link frames (Luh, Walker and
//! Paul), standard DH. The mass matrix is built column by column from the same recursion
//! (unit accelerations, no velocity, no gravity), and forward dynamics solves with Cholesky.
//! Everything is fixed-size (nalgebra static types): no heap, no panic. The `*_unchecked`
//! methods expect finite inputs; the checked ones report a non-finite input as an error.

use crate::error::PlantError;
use crate::friction::{DEFAULT_SMOOTHING_RAD_S, Friction};
use crate::params::{DRIVES, GRAVITY_M_S2, LINKS, LinkInertia};
use kinematics::{ArmGeometry, DhLink, Matrix3, Vector3};

/// Geometry, mass properties, drive inertia and friction of the arm.
#[derive(Debug, Clone, Copy)]
pub struct Dynamics {
    mass: [f64; 3],
    com: [Vector3; 3],
    inertia: [Matrix3; 3],
    /// `R_i^T z`: the joint axis of link `i` in link `i`'s frame (constant: `[0, s_alpha, c_alpha]`).
    axis: [Vector3; 3],
    /// Origin of frame `i` seen from origin `i-1`, in frame `i`: `[a, d s_alpha, d c_alpha]`.
    pstar: [Vector3; 3],
    /// Reflected rotor inertia `G^2 Jm` (kg m^2).
    rotor: Vector3,
    gravity: Vector3,
    friction: Friction,
}

/// The rotations of one configuration, computed once and shared by every recursion on it.
#[derive(Debug, Clone, Copy)]
pub struct Frames {
    /// `R_i`: frame `i` axes in frame `i-1`.
    rot: [Matrix3; 3],
}

impl Default for Dynamics {
    fn default() -> Self {
        Self::puma560()
    }
}

impl Dynamics {
    /// The PUMA 560 of `params/puma560_params.json`, with the default friction smoothing.
    pub fn puma560() -> Self {
        Self::new(
            ArmGeometry::PUMA560.dh_links(),
            &LINKS,
            Friction::from_drives(&DRIVES, DEFAULT_SMOOTHING_RAD_S),
        )
    }

    /// An arm of the given links and friction, with the PUMA's rotor inertias and gravity.
    pub fn new(links: [DhLink; 3], inertia: &[LinkInertia; 3], friction: Friction) -> Self {
        let v = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        Self {
            mass: inertia.map(|l| l.mass_kg),
            com: inertia.map(|l| v(l.com_m)),
            inertia: inertia.map(|l| Matrix3::from_fn(|r, c| l.inertia_kgm2[r][c])),
            axis: links.map(|l| Vector3::new(0.0, l.alpha_rad.sin(), l.alpha_rad.cos())),
            pstar: links.map(|l| Vector3::new(l.a_m, l.d_m * l.alpha_rad.sin(), l.d_m * l.alpha_rad.cos())),
            rotor: Vector3::from_fn(|j, _| DRIVES[j].rotor_inertia_kgm2 * DRIVES[j].gear_ratio.powi(2)),
            gravity: v(GRAVITY_M_S2),
            friction,
        }
    }

    /// This arm with another friction model (`Friction::none()` for conservation checks).
    pub fn with_friction(mut self, friction: Friction) -> Self {
        self.friction = friction;
        self
    }

    /// The friction model in use.
    pub fn friction(&self) -> &Friction {
        &self.friction
    }

    /// Reflected rotor inertia `G^2 Jm` per joint (kg m^2).
    pub fn rotor_inertia(&self) -> Vector3 {
        self.rotor
    }

    /// The link rotations at `q`.
    pub fn frames(&self, q: &Vector3) -> Frames {
        Frames {
            rot: std::array::from_fn(|i| {
                let (s, c) = q[i].sin_cos();
                let (sa, ca) = (self.axis[i].y, self.axis[i].z);
                Matrix3::new(c, -s * ca, s * sa, s, c * ca, -c * sa, 0.0, sa, ca)
            }),
        }
    }

    /// Recursive Newton-Euler: the joint torques of the rigid links (no rotors, no friction)
    /// for joint velocity `qd`, acceleration `qdd`, and base acceleration `-gravity`.
    pub fn rne(&self, frames: &Frames, qd: &Vector3, qdd: &Vector3, gravity: &Vector3) -> Vector3 {
        let z = Vector3::z();
        let mut w = Vector3::zeros();
        let mut wd = Vector3::zeros();
        let mut vd = -gravity;
        let mut force = [Vector3::zeros(); 3];
        let mut moment = [Vector3::zeros(); 3];
        for i in 0..3 {
            let rt = frames.rot[i].transpose();
            let p = &self.pstar[i];
            let r = &self.com[i];
            wd = rt * (wd + z * qdd[i] + w.cross(&(z * qd[i])));
            w = rt * (w + z * qd[i]);
            vd = wd.cross(p) + w.cross(&w.cross(p)) + rt * vd;
            let vc = vd + wd.cross(r) + w.cross(&w.cross(r));
            force[i] = vc * self.mass[i];
            moment[i] = self.inertia[i] * wd + w.cross(&(self.inertia[i] * w));
        }
        // Backward: f, n are the force and moment that link i-1 exerts on link i, about
        // origin i-1, in frame i.
        let mut f = Vector3::zeros();
        let mut n = Vector3::zeros();
        let mut tau = Vector3::zeros();
        for i in (0..3).rev() {
            let (f_out, n_out) = if i == 2 { (f, n) } else { (frames.rot[i + 1] * f, frames.rot[i + 1] * n) };
            let p = &self.pstar[i];
            n = n_out + p.cross(&f_out) + (p + self.com[i]).cross(&force[i]) + moment[i];
            f = f_out + force[i];
            tau[i] = n.dot(&self.axis[i]);
        }
        tau
    }

    /// Rigid-body mass matrix `M(q)`, without the rotors.
    ///
    /// Column `j` is the Newton-Euler torque of a unit acceleration of joint `j` with no
    /// velocity and no gravity. Links before `j` then stay still, and by symmetry only the
    /// torques of joints `j..3` are needed, so the recursion for column `j` runs over links
    /// `j..3` only and drops every velocity term.
    pub fn mass_matrix_rigid_unchecked(&self, frames: &Frames) -> Matrix3 {
        let z = Vector3::z();
        let mut m = Matrix3::zeros();
        let mut force = [Vector3::zeros(); 3];
        let mut moment = [Vector3::zeros(); 3];
        for j in 0..3 {
            let mut wd = z;
            let mut vd = Vector3::zeros();
            for i in j..3 {
                let rt = frames.rot[i].transpose();
                wd = rt * wd;
                vd = wd.cross(&self.pstar[i]) + rt * vd;
                force[i] = (vd + wd.cross(&self.com[i])) * self.mass[i];
                moment[i] = self.inertia[i] * wd;
            }
            let mut f = Vector3::zeros();
            let mut n = Vector3::zeros();
            for i in (j..3).rev() {
                let (f_out, n_out) =
                    if i == 2 { (f, n) } else { (frames.rot[i + 1] * f, frames.rot[i + 1] * n) };
                let p = &self.pstar[i];
                n = n_out + p.cross(&f_out) + (p + self.com[i]).cross(&force[i]) + moment[i];
                f = f_out + force[i];
                m[(i, j)] = n.dot(&self.axis[i]);
                m[(j, i)] = m[(i, j)];
            }
        }
        m
    }

    /// Mass matrix including the reflected rotor inertia, `M(q) + diag(G^2 Jm)`.
    pub fn mass_matrix_unchecked(&self, frames: &Frames) -> Matrix3 {
        self.mass_matrix_rigid_unchecked(frames) + Matrix3::from_diagonal(&self.rotor)
    }

    /// Forward dynamics: `qdd` from `q`, `qd` and the applied joint torque `tau`, with friction.
    /// Joints marked in `held` are held still (a brake or an end stop): their `qdd` is zero
    /// and the other joints move as the constrained system does.
    pub fn forward_unchecked(
        &self,
        q: &Vector3,
        qd: &Vector3,
        tau: &Vector3,
        held: [bool; 3],
    ) -> Result<Vector3, PlantError> {
        let frames = self.frames(q);
        let bias = self.rne(&frames, qd, &Vector3::zeros(), &self.gravity);
        let mut m = self.mass_matrix_unchecked(&frames);
        let mut rhs = tau + self.friction.torque(qd) - bias;
        for (j, &h) in held.iter().enumerate() {
            if h {
                m.set_row(j, &Vector3::ith(j, 1.0).transpose());
                m.set_column(j, &Vector3::ith(j, 1.0));
                rhs[j] = 0.0;
            }
        }
        let chol = m.cholesky().ok_or(PlantError::SingularMassMatrix { q: (*q).into() })?;
        Ok(chol.solve(&rhs))
    }

    /// Forward dynamics of the free arm (see [`Dynamics::forward_unchecked`]), inputs checked.
    pub fn forward(&self, q: &Vector3, qd: &Vector3, tau: &Vector3) -> Result<Vector3, PlantError> {
        check("q", q)?;
        check("qd", qd)?;
        check("tau", tau)?;
        let qdd = self.forward_unchecked(q, qd, tau, [false; 3])?;
        check("qdd", &qdd)?;
        Ok(qdd)
    }

    /// Full inverse dynamics: `(M + diag(G^2 Jm)) qdd + C qd + g - tau_friction`.
    pub fn inverse(&self, q: &Vector3, qd: &Vector3, qdd: &Vector3) -> Result<Vector3, PlantError> {
        check("q", q)?;
        check("qd", qd)?;
        check("qdd", qdd)?;
        let frames = self.frames(q);
        Ok(self.rne(&frames, qd, qdd, &self.gravity) + self.rotor.component_mul(qdd)
            - self.friction.torque(qd))
    }

    /// Rigid-body inverse dynamics: no rotors, no friction.
    pub fn inverse_rigid(&self, q: &Vector3, qd: &Vector3, qdd: &Vector3) -> Result<Vector3, PlantError> {
        check("q", q)?;
        check("qd", qd)?;
        check("qdd", qdd)?;
        Ok(self.rne(&self.frames(q), qd, qdd, &self.gravity))
    }

    /// Mass matrix with rotors, inputs checked.
    pub fn mass_matrix(&self, q: &Vector3) -> Result<Matrix3, PlantError> {
        check("q", q)?;
        Ok(self.mass_matrix_unchecked(&self.frames(q)))
    }

    /// Gravity torque `g(q)`: what the joints must apply to hold the arm still.
    pub fn gravity_torque(&self, q: &Vector3) -> Result<Vector3, PlantError> {
        check("q", q)?;
        Ok(self.rne(&self.frames(q), &Vector3::zeros(), &Vector3::zeros(), &self.gravity))
    }

    /// Coriolis and centripetal torque `C(q, qd) qd`.
    pub fn coriolis(&self, q: &Vector3, qd: &Vector3) -> Result<Vector3, PlantError> {
        check("q", q)?;
        check("qd", qd)?;
        Ok(self.rne(&self.frames(q), qd, &Vector3::zeros(), &Vector3::zeros()))
    }

    /// The Coriolis matrix `C(q, qd)` in Christoffel form, for which `Mdot - 2C` is
    /// skew-symmetric. Built from the Newton-Euler velocity terms alone: the quadratic form
    /// `h(u) = C(q, u) u` is polarised into its symmetric bilinear form `b(u, v)`, and
    /// column `j` of `C` is `sum_k b(e_j, e_k) qd_k`.
    pub fn coriolis_matrix(&self, q: &Vector3, qd: &Vector3) -> Result<Matrix3, PlantError> {
        check("q", q)?;
        check("qd", qd)?;
        let frames = self.frames(q);
        let zero = Vector3::zeros();
        let h = |u: &Vector3| self.rne(&frames, u, &zero, &zero);
        let e = [Vector3::x(), Vector3::y(), Vector3::z()];
        let diag = e.map(|ej| h(&ej));
        let b = |j: usize, k: usize| {
            if j == k { diag[j] } else { (h(&(e[j] + e[k])) - diag[j] - diag[k]) * 0.5 }
        };
        let mut c = Matrix3::zeros();
        for j in 0..3 {
            let col = b(j, 0) * qd[0] + b(j, 1) * qd[1] + b(j, 2) * qd[2];
            c.set_column(j, &col);
        }
        Ok(c)
    }

    /// Friction torque acting on each joint (opposes the motion).
    pub fn friction_torque(&self, qd: &Vector3) -> Result<Vector3, PlantError> {
        check("qd", qd)?;
        Ok(self.friction.torque(qd))
    }

    /// Kinetic energy `qd^T (M + diag(G^2 Jm)) qd / 2` (J), rotors included.
    pub fn kinetic_energy(&self, q: &Vector3, qd: &Vector3) -> Result<f64, PlantError> {
        Ok(0.5 * qd.dot(&(self.mass_matrix(q)? * qd)))
    }

    /// Potential energy `-sum m_i g . c_i` (J), zero with every centre of mass at the shoulder height.
    pub fn potential_energy(&self, q: &Vector3) -> Result<f64, PlantError> {
        check("q", q)?;
        let frames = self.frames(q);
        let mut rot = Matrix3::identity();
        let mut origin = Vector3::zeros();
        let mut energy = 0.0;
        for i in 0..3 {
            rot *= frames.rot[i];
            origin += rot * self.pstar[i];
            let com = origin + rot * self.com[i];
            energy -= self.mass[i] * self.gravity.dot(&com);
        }
        Ok(energy)
    }
}

fn check(what: &'static str, v: &Vector3) -> Result<(), PlantError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(j) => Err(PlantError::NonFinite { what, joint: j + 1, value: v[j] }),
        None => Ok(()),
    }
}
