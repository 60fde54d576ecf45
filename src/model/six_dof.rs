//! The 6-DOF plant core (issue 40): Fossen's vectorial model of an underwater vehicle with its
//! propeller and fins in physical units, as pure numerics over [`Num`]
//! (docs/model.md, "Six degrees of freedom (the plant core)").
//!
//! ```text
//! M nu_r_dot + C_RB(nu_r) nu_r + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau,
//! nu = nu_r + nu_c,   eta_dot = J(eta) nu
//! ```
//!
//! `eta = (x, y, z, phi, theta, psi)` [m, m, m, rad, rad, rad] is the earth-fixed (NED) position
//! and the zyx Euler angles (roll, pitch, yaw); `nu = (u, v, w, p, q, r)` [m/s, m/s, m/s, rad/s,
//! rad/s, rad/s] the body velocities over ground, about the body origin CO; `nu_c` the current
//! in the body frame and `nu_r = nu - nu_c` the velocity through the water. `tau` holds the
//! propeller, fin, hull lift/drag and cross-flow forces and moments [N, N m]. The state also
//! carries the actuators: propeller speed `n` [rpm], rudder `delta_r` and stern-plane `delta_s`
//! deflections [rad] ([`STATE_N`] entries, indices [`N_RPM`], [`DELTA_R`], [`DELTA_S`]).
//!
//! Every place where the anchor (Fossen's Python Vehicle Simulator at commit
//! c717e073d7a839dcb5956cf20c595132f1fa249a, its REMUS-100) departs from the textbook form is a
//! parameter value here, never a branch: [`SixDofParams::remus100_fossen`] sets each, and the
//! docs list them. Nothing here is wired into the simulator, the shaders or the study files yet.
//!
//! The parameters are [`SixDofParams<f64>`]; [`SixDof::new`] prepares them for a lane type
//! (the mass matrix and its inverse computed once in `f64`, every value then rounded to the lane
//! type), and [`SixDof::derivatives`] / [`SixDof::rk4_step`] evaluate the model. The RK4 step is
//! for checking the model only; the project's integrator lives in `src/sim`.

use crate::{Num, Real};

/// Number of state entries: `eta` (6), `nu` (6), `n`, `delta_r`, `delta_s`.
pub const STATE_N: usize = 15;
/// Index of the first velocity `u` in the state (`eta` is `0..6`, `nu` is `6..12`).
pub const NU: usize = 6;
/// Index of the propeller speed `n` [rpm].
pub const N_RPM: usize = 12;
/// Index of the rudder deflection `delta_r` [rad].
pub const DELTA_R: usize = 13;
/// Index of the stern-plane deflection `delta_s` [rad].
pub const DELTA_S: usize = 14;

/// A first-order actuator with a range and a rate limit: the propeller's rpm and each fin's
/// deflection (one model for all three; fidelity fix 1's fin is the same idea).
///
/// `x_dot = clamp((clamp(x_c, -limit, limit) - clamp(x, -limit, limit)) / time_constant,
/// -rate, rate)`, and the forces use `clamp(x, -limit, limit)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Actuator<T = f64> {
    /// Range `|x| <= limit` [rad for a fin, rpm for the propeller].
    pub limit: T,
    /// Rate limit `|x_dot| <= rate` [rad/s, rpm/s]; `f64::INFINITY` for none.
    pub rate: T,
    /// First-order time constant [s].
    pub time_constant: T,
}

/// A propeller on the body x axis through the CO.
///
/// With `n_s = n / 60` [1/s] and the advance speed `V_a = wake_factor * |nu_1 - k nu_c|`
/// (`k = inflow_relative`; `nu_1` the linear velocities) the open-water thrust and torque are
/// `X_p = rho D^4 (K_T0 |n_s| n_s + K_TJ (V_a / D) |n_s|)` and
/// `Q_p = rho D^5 (K_Q0 |n_s| n_s + K_QJ (V_a / D) |n_s|)` for `n_s > 0` (`K_T = K_T0 + K_TJ J`,
/// `J = V_a / (n_s D)`, the linear fit of a Wageningen curve), the `J` terms dropped for
/// `n_s <= 0`. The hull gets `(1 - thrust_deduction) X_p` in surge and `torque_scale Q_p` in
/// roll.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Propeller<T = f64> {
    /// rpm command to state `n` [rpm, rpm/s, s].
    pub actuator: Actuator<T>,
    /// Diameter `D` [m].
    pub diameter: T,
    /// Thrust coefficient at `J = 0`, `K_T0` [-].
    pub kt0: T,
    /// Slope of the thrust coefficient in the advance ratio, `K_TJ = dK_T/dJ` [-].
    pub kt_j: T,
    /// Torque coefficient at `J = 0`, `K_Q0` [-].
    pub kq0: T,
    /// Slope of the torque coefficient, `K_QJ = dK_Q/dJ` [-].
    pub kq_j: T,
    /// Advance speed over the speed that sets it, `1 - w` (`w` the wake fraction) [-].
    pub wake_factor: T,
    /// Thrust deduction `t`: the hull gets `(1 - t) X_p` [-].
    pub thrust_deduction: T,
    /// Roll moment on the hull per unit propeller torque (sign: its direction) [-]. Textbook
    /// `-1` or `1` (reaction torque); the anchor `0.1`.
    pub torque_scale: T,
    /// `k` in `V_a`: 1 for the speed through the water (textbook), 0 for the speed over ground
    /// (the anchor) [-].
    pub inflow_relative: T,
}

/// A control fin (or a pair acting together): lift and drag at its local flow speed.
///
/// For the rudder the transverse flow at the fin is `v_f = v_r + k x r` (`k = inflow`), for the
/// stern plane `w_f = w_r - k x q`; the local flow speed is `U_f^2 = u_r^2 + v_f^2` (`w_f`), the
/// effective angle `delta_e = delta + k atan2(v_f, |u_r|)` and, with `q_f = rho U_f^2 area / 2`,
/// the fin's force is `-q_f cl_delta delta_e` in sway (heave) and `-q_f cd_delta2 delta_e^2` in
/// surge. The rudder's yaw moment is `x Y`, the stern plane's pitch moment `-x Z`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Fin<T = f64> {
    /// Deflection command to state `delta` [rad, rad/s, s].
    pub actuator: Actuator<T>,
    /// Planform area (of the pair) [m^2].
    pub area: T,
    /// Lift slope `C_L,delta` [1/rad].
    pub cl_delta: T,
    /// Drag coefficient on `delta_e^2` [1/rad^2] (the anchor: `cl_delta`).
    pub cd_delta2: T,
    /// Position of the fin's centre of pressure along the body x axis [m].
    pub x: T,
    /// Stall angle [rad]: [`SixDofParams::check`] refuses a `limit` beyond it (the force stays
    /// linear; the limit is what keeps it within the linear range).
    pub stall: T,
    /// `k` above: 1 to include the fin's own transverse flow (sway or heave at the fin from the
    /// body's velocity and rotation) in its angle of attack and speed, 0 for the deflection
    /// alone at the hull's speed (the anchor) [-].
    pub inflow: T,
}

/// Cross-flow drag of the hull by strip theory, in sway and yaw (and, by `dofs`, heave and
/// pitch): `Y = -sum_i rho/2 width cd |v_r + x_i r| (v_r + x_i r) dx`, `N = sum_i x_i (..)`,
/// `Z = -sum_i rho/2 width cd |w_r - x_i q| (w_r - x_i q) dx`, `M = -sum_i x_i (..)` over the
/// strips `x_i = x0 + i dx`, `i = 0 .. strips - 1`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CrossFlow<T = f64> {
    /// 2-D cross-flow drag coefficient `C_d,2D` [-].
    pub cd: T,
    /// Projected width of the hull (draft and beam for a body of revolution) [m].
    pub width: T,
    /// First strip's x position [m].
    pub x0: T,
    /// Strip width [m].
    pub dx: T,
    /// Number of strips (midpoint rule: `L / dx` strips from `x0 = -L/2 + dx/2`).
    pub strips: usize,
    /// Gains of the drag in (sway, heave, pitch, yaw) [-]: 1 on, 0 off.
    pub dofs: [T; 4],
}

/// Hull lift and drag as a low-aspect wing (Beard and McLain): with `alpha = atan2(w_r, u_r)`,
/// `beta = atan2(v_r, u_r)`, `U_r = |nu_r,1|`, `q_h = rho U_r^2 area / 2`,
/// `C_L = cl_alpha alpha`, `C_Lh = sway cl_alpha beta`,
/// `C_D = cd0 + (C_L^2 + C_Lh^2) / (pi oswald aspect)`:
/// `X = q_h (-C_D cos alpha + C_L sin alpha + C_Lh sin beta)`,
/// `Z = q_h (-C_D sin alpha - C_L cos alpha)`, `Y = -q_h C_Lh cos beta`, and the lift's moments
/// `M = -arm Z_L`, `N = arm Y_L` (`Z_L = -q_h C_L cos alpha`, `Y_L = Y`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HullLift<T = f64> {
    /// Reference area `S` [m^2].
    pub area: T,
    /// Zero-lift (parasitic) drag coefficient `C_D0` on `area` [-].
    pub cd0: T,
    /// Lift slope `C_L,alpha` [1/rad].
    pub cl_alpha: T,
    /// Aspect ratio `AR = b^2 / S` of the induced drag [-].
    pub aspect: T,
    /// Oswald efficiency `e` [-].
    pub oswald: T,
    /// Gain of the same lift in the horizontal plane (sideslip `beta`) [-]: 1 for a body of
    /// revolution, 0 for the anchor (vertical plane only).
    pub sway: T,
    /// Centre of pressure of the lift along x [m]: the moment arm; 0 for no moment (the anchor).
    pub arm: T,
}

/// The 6-DOF vehicle: rigid body, hydrodynamics, actuators (every field with its unit).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SixDofParams<T = f64> {
    /// Water density `rho` [kg/m^3].
    pub rho: T,
    /// Acceleration of gravity `g` [m/s^2].
    pub gravity: T,
    /// Rigid-body mass `m` [kg] (weight `W = m g`).
    pub mass: T,
    /// Inertia tensor about the CG, `I_g` [kg m^2] (symmetric).
    pub inertia_cg: [[T; 3]; 3],
    /// Centre of gravity from the CO, body frame, `r_g` [m].
    pub r_g: [T; 3],
    /// Centre of buoyancy from the CO, `r_b` [m].
    pub r_b: [T; 3],
    /// Buoyancy `B` [N].
    pub buoyancy: T,
    /// Added mass `M_A` about the CO [kg, kg m, kg m^2 by block], the full 6x6 (symmetric).
    pub added_mass: [[T; 6]; 6],
    /// Gain on the rigid-body Coriolis and centripetal matrix `C_RB` [-] (1: textbook).
    pub coriolis_rb: T,
    /// Entry-wise gains on the added-mass Coriolis matrix `C_A` [-] (all 1: textbook; a
    /// symmetric pattern keeps `C_A` skew-symmetric).
    pub coriolis_added: [[T; 6]; 6],
    /// Linear damping `D_l` (diagonal) [kg/s, kg/s, kg/s, kg m^2/s, kg m^2/s, kg m^2/s].
    pub damping_linear: [T; 6],
    /// Fade of each linear damping with the relative speed: `D_l,i exp(-fade_i U_r)` [s/m]
    /// (0: textbook).
    pub damping_fade: [T; 6],
    /// Quadratic damping on `|nu_r,i| nu_r,i` (diagonal) [kg/m, kg/m, kg/m, kg m^2, kg m^2,
    /// kg m^2].
    pub damping_quadratic: [T; 6],
    /// Cross-flow drag.
    pub crossflow: CrossFlow<T>,
    /// Hull lift and drag.
    pub hull: HullLift<T>,
    /// The propeller.
    pub propeller: Propeller<T>,
    /// The rudder (deflection `delta_r`, sway force and yaw moment).
    pub rudder: Fin<T>,
    /// The stern planes (deflection `delta_s`, heave force and pitch moment).
    pub stern_plane: Fin<T>,
    /// How the earth-frame current is rotated into the body [-]: `nu_c = R(k phi, k theta,
    /// psi)^T v_c` and `nu_c_dot = -(k p, k q, r) x nu_c` with `k` this value: 1 is the
    /// textbook (constant current, full rotation), 0 the anchor (yaw only).
    pub current_tilt: T,
    /// Whether a centre of gravity at or above the centre of buoyancy (no roll stability) is
    /// meant; else [`SixDofParams::check`] refuses it.
    pub roll_unstable_ok: bool,
}

impl<T: Copy> Actuator<T> {
    /// Every value through `f`.
    pub fn map<U>(&self, f: impl Fn(T) -> U) -> Actuator<U> {
        Actuator {
            limit: f(self.limit),
            rate: f(self.rate),
            time_constant: f(self.time_constant),
        }
    }
}

impl<T: Copy> Propeller<T> {
    /// Every value through `f`.
    pub fn map<U>(&self, f: impl Fn(T) -> U) -> Propeller<U> {
        Propeller {
            actuator: self.actuator.map(&f),
            diameter: f(self.diameter),
            kt0: f(self.kt0),
            kt_j: f(self.kt_j),
            kq0: f(self.kq0),
            kq_j: f(self.kq_j),
            wake_factor: f(self.wake_factor),
            thrust_deduction: f(self.thrust_deduction),
            torque_scale: f(self.torque_scale),
            inflow_relative: f(self.inflow_relative),
        }
    }
}

impl<T: Copy> Fin<T> {
    /// Every value through `f`.
    pub fn map<U>(&self, f: impl Fn(T) -> U) -> Fin<U> {
        Fin {
            actuator: self.actuator.map(&f),
            area: f(self.area),
            cl_delta: f(self.cl_delta),
            cd_delta2: f(self.cd_delta2),
            x: f(self.x),
            stall: f(self.stall),
            inflow: f(self.inflow),
        }
    }
}

impl<T: Copy> SixDofParams<T> {
    /// Every value through `f` (the strip count and the flag stay).
    pub fn map<U: Copy>(&self, f: impl Fn(T) -> U) -> SixDofParams<U> {
        let m3 = |a: [T; 3]| a.map(&f);
        let m6 = |a: [T; 6]| a.map(&f);
        let cf = &self.crossflow;
        let h = &self.hull;
        SixDofParams {
            rho: f(self.rho),
            gravity: f(self.gravity),
            mass: f(self.mass),
            inertia_cg: self.inertia_cg.map(m3),
            r_g: m3(self.r_g),
            r_b: m3(self.r_b),
            buoyancy: f(self.buoyancy),
            added_mass: self.added_mass.map(m6),
            coriolis_rb: f(self.coriolis_rb),
            coriolis_added: self.coriolis_added.map(m6),
            damping_linear: m6(self.damping_linear),
            damping_fade: m6(self.damping_fade),
            damping_quadratic: m6(self.damping_quadratic),
            crossflow: CrossFlow {
                cd: f(cf.cd),
                width: f(cf.width),
                x0: f(cf.x0),
                dx: f(cf.dx),
                strips: cf.strips,
                dofs: cf.dofs.map(&f),
            },
            hull: HullLift {
                area: f(h.area),
                cd0: f(h.cd0),
                cl_alpha: f(h.cl_alpha),
                aspect: f(h.aspect),
                oswald: f(h.oswald),
                sway: f(h.sway),
                arm: f(h.arm),
            },
            propeller: self.propeller.map(&f),
            rudder: self.rudder.map(&f),
            stern_plane: self.stern_plane.map(&f),
            current_tilt: f(self.current_tilt),
            roll_unstable_ok: self.roll_unstable_ok,
        }
    }
}

/// `S(a)`, the cross-product matrix: `S(a) b = a x b`.
fn skew(a: [f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}

impl SixDofParams<f64> {
    /// Fossen's REMUS-100 as his Python Vehicle Simulator models it
    /// (`src/python_vehicle_simulator/vehicles/remus100.py` at commit
    /// c717e073d7a839dcb5956cf20c595132f1fa249a, "remus100.py:LINE" below, and
    /// `lib/gnc.py`, "gnc.py:LINE"). Derived values repeat that file's derivation (a prolate
    /// spheroid of the hull's length and diameter).
    pub fn remus100_fossen() -> Self {
        use std::f64::consts::PI;
        let rho = 1026.0; // remus100.py:83 (also gnc.py:212 and :256)
        let g = 9.81; // remus100.py:84
        let length = 1.6; // remus100.py:110
        let diam = 0.19; // remus100.py:111
        let a = length / 2.0; // remus100.py:139, semi-axes
        let b = diam / 2.0; // remus100.py:140
        let s_hull = 0.7 * length * diam; // remus100.py:138, 70% of L x diam
        let z_g = 0.02; // remus100.py:141, r_bg = (0, 0, 0.02)

        // Rigid body (remus100.py:151-154): the spheroid's mass and inertias about the CG.
        let m = 4.0 / 3.0 * PI * rho * a * b * b;
        let ix = 2.0 / 5.0 * m * b * b;
        let iy = 1.0 / 5.0 * m * (a * a + b * b);
        // Added mass (remus100.py:164-178): Lamb's k-factors of the spheroid, roll 0.3 Ix.
        let e = (1.0 - (b / a) * (b / a)).sqrt();
        let log = ((1.0 + e) / (1.0 - e)).ln();
        let alpha0 = 2.0 * (1.0 - e * e) / e.powi(3) * (0.5 * log - e);
        let beta0 = 1.0 / (e * e) - (1.0 - e * e) / (2.0 * e.powi(3)) * log;
        let k1 = alpha0 / (2.0 - alpha0);
        let k2 = beta0 / (2.0 - beta0);
        let k_prime = e.powi(4) * (beta0 - alpha0)
            / ((2.0 - e * e) * (2.0 * e * e - (2.0 - e * e) * (beta0 - alpha0)));
        let ma = [m * k1, m * k2, m * k2, 0.3 * ix, k_prime * iy, k_prime * iy];
        let mut added_mass = [[0.0; 6]; 6];
        for (i, row) in added_mass.iter_mut().enumerate() {
            row[i] = ma[i];
        }
        let inertia_cg = [[ix, 0.0, 0.0], [0.0, iy, 0.0], [0.0, 0.0, iy]];
        let weight = m * g; // remus100.py:160-161, W = m g, B = W

        // The diagonal of M = M_RB + M_A about the CO (remus100.py:181), which the linear
        // damping is written in.
        let mut base = Self {
            rho,
            gravity: g,
            mass: m,
            inertia_cg,
            r_g: [0.0, 0.0, z_g],
            r_b: [0.0; 3], // remus100.py:142
            buoyancy: weight,
            added_mass,
            coriolis_rb: 1.0,
            coriolis_added: [[1.0; 6]; 6],
            damping_linear: [0.0; 6],
            damping_fade: [0.0; 6],
            damping_quadratic: [0.0; 6],
            crossflow: CrossFlow {
                cd: 0.0,
                width: diam,
                x0: 0.0,
                dx: 1.0,
                strips: 0,
                dofs: [0.0; 4],
            },
            hull: HullLift {
                area: 0.0,
                cd0: 0.0,
                cl_alpha: 0.0,
                aspect: 1.0,
                oswald: 1.0,
                sway: 0.0,
                arm: 0.0,
            },
            propeller: Propeller {
                actuator: Actuator {
                    limit: 1.0,
                    rate: f64::INFINITY,
                    time_constant: 1.0,
                },
                diameter: 1.0,
                kt0: 0.0,
                kt_j: 0.0,
                kq0: 0.0,
                kq_j: 0.0,
                wake_factor: 1.0,
                thrust_deduction: 0.0,
                torque_scale: 0.0,
                inflow_relative: 0.0,
            },
            rudder: Fin {
                actuator: Actuator {
                    limit: 1.0,
                    rate: f64::INFINITY,
                    time_constant: 1.0,
                },
                area: 0.0,
                cl_delta: 0.0,
                cd_delta2: 0.0,
                x: 0.0,
                stall: 1.0,
                inflow: 0.0,
            },
            stern_plane: Fin {
                actuator: Actuator {
                    limit: 1.0,
                    rate: f64::INFINITY,
                    time_constant: 1.0,
                },
                area: 0.0,
                cl_delta: 0.0,
                cd_delta2: 0.0,
                x: 0.0,
                stall: 1.0,
                inflow: 0.0,
            },
            current_tilt: 0.0,
            roll_unstable_ok: false,
        };
        let mm = base.mass_matrix();
        let md: [f64; 6] = std::array::from_fn(|i| mm[i][i]);
        // Natural frequencies in roll and pitch (remus100.py:185-188), W (z_g - z_b) / M_ii.
        let w_roll = (weight * z_g / md[3]).sqrt();
        let w_pitch = (weight * z_g / md[4]).sqrt();
        // Linear damping (remus100.py:203-208 and :339-346): time constants 20 s in surge, sway
        // and heave, 1 s in yaw; damping ratios 0.3 in roll, 0.8 in pitch.
        base.damping_linear = [
            md[0] / 20.0,
            md[1] / 20.0,
            md[2] / 20.0,
            md[3] * 2.0 * 0.3 * w_roll,
            md[4] * 2.0 * 0.8 * w_pitch,
            md[5] / 1.0,
        ];
        // Departure: the linear surge and sway damping fade as exp(-3 U_r)
        // (remus100.py:349-350).
        base.damping_fade = [3.0, 3.0, 0.0, 0.0, 0.0, 0.0];
        // Departure: the added-mass Coriolis entries (4,0), (0,4), (4,2), (2,4), (5,0), (0,5),
        // (5,1), (1,5) are zeroed, i.e. the Munk moments in pitch and yaw (remus100.py:327-334).
        for (i, j) in [(4, 0), (4, 2), (5, 0), (5, 1)] {
            base.coriolis_added[i][j] = 0.0;
            base.coriolis_added[j][i] = 0.0;
        }
        // Cross-flow drag (gnc.py:204-233, called at remus100.py:353 with L, B = T = diam):
        // Hoerner's 2-D coefficient at B / 2T = 0.5, interpolated linearly between the table's
        // points (0.4933, 1.2108) and (0.5585, 1.0836) (gnc.py:188-196, np.interp); 21 strips
        // x_i = -L/2 + i L/20, each weighted L/20 (gnc.py:213-228: i = 0..20 inclusive, so the
        // rule spans 21/20 of the hull; a departure from the midpoint rule, `strips = 20`,
        // `x0 = -L/2 + dx/2`); departure: sway and yaw only.
        let hoerner = 1.2108 + (0.5 - 0.4933) * ((1.0836 - 1.2108) / (0.5585 - 0.4933));
        base.crossflow = CrossFlow {
            cd: hoerner,
            width: diam,
            x0: -length / 2.0,
            dx: length / 20.0,
            strips: 21,
            dofs: [1.0, 0.0, 0.0, 1.0],
        };
        // Hull lift and drag (gnc.py:236-339 via remus100.py:352): a wing of span diam and
        // area S; C_D0 from Allen et al.'s Cd = 0.42 on the frontal area (remus100.py:147-148);
        // CL_alpha = pi AR / (1 + sqrt(1 + (AR/2)^2)) (gnc.py:311), Oswald e = 0.7 (gnc.py:307);
        // departures: no sideslip lift (alpha only, remus100.py:260) and no moment.
        let aspect = diam * diam / s_hull;
        base.hull = HullLift {
            area: s_hull,
            cd0: 0.42 * PI * b * b / s_hull,
            cl_alpha: PI * aspect / (1.0 + (1.0 + (aspect / 2.0) * (aspect / 2.0)).sqrt()),
            aspect,
            oswald: 0.7,
            sway: 0.0,
            arm: 0.0,
        };
        // Propeller (remus100.py:284-319): D = 0.14 m, thrust deduction 0.1, V_a = 0.944 U with
        // U the speed over ground (remus100.py:261, :288: departure, `inflow_relative = 0`),
        // K_T and K_Q linear in J between J = 0 and Ja_max = 0.6632 (Wageningen B3-71.8);
        // limit 1525 rpm, time constant 1 s, no rate limit (remus100.py:127, :129, :389);
        // departure: the roll torque divided by 10 (remus100.py:377).
        let ja_max = 0.6632;
        base.propeller = Propeller {
            actuator: Actuator {
                limit: 1525.0,
                rate: f64::INFINITY,
                time_constant: 1.0,
            },
            diameter: 0.14,
            kt0: 0.4566,
            kt_j: (0.1798 - 0.4566) / ja_max,
            kq0: 0.0700,
            kq_j: (0.0312 - 0.0700) / ja_max,
            wake_factor: 0.944,
            thrust_deduction: 0.1,
            torque_scale: 0.1,
            inflow_relative: 0.0,
        };
        // Fins (remus100.py:190-200, :359-378): each pair 2 x 0.00665 m^2 at x = -L/2, lift
        // slopes 0.5 (rudder) and 0.7 (stern planes), drag CL delta^2, at the hull's horizontal
        // (vertical) relative speed without the fin's own inflow (`inflow = 0`); limits 15 deg,
        // time constant 0.1 s, no rate limit (remus100.py:125-128). The anchor has no stall;
        // 25 deg is auvmc's assumption for these low-aspect fins, used by `check` only.
        let fin = |cl: f64| Fin {
            actuator: Actuator {
                limit: 15.0 * PI / 180.0,
                rate: f64::INFINITY,
                time_constant: 0.1,
            },
            area: 2.0 * 0.00665,
            cl_delta: cl,
            cd_delta2: cl,
            x: -a,
            stall: 25.0 * PI / 180.0,
            inflow: 0.0,
        };
        base.rudder = fin(0.5);
        base.stern_plane = fin(0.7);
        // Departure: the current is rotated by the yaw angle only and differentiated with r
        // alone (remus100.py:254-258).
        base.current_tilt = 0.0;
        base
    }

    /// Weight `W = m g` [N].
    pub fn weight(&self) -> f64 {
        self.mass * self.gravity
    }

    /// The rigid-body mass matrix about the CO, `M_RB = [[m I, -m S(r_g)], [m S(r_g),
    /// I_g - m S(r_g)^2]]` (Fossen 2021, eq. 3.44) [kg, kg m, kg m^2 by block].
    pub fn rigid_body_mass(&self) -> [[f64; 6]; 6] {
        let m = self.mass;
        let s = skew(self.r_g);
        let mut out = [[0.0; 6]; 6];
        for i in 0..3 {
            out[i][i] = m;
            for j in 0..3 {
                out[i][3 + j] = -m * s[i][j];
                out[3 + i][j] = m * s[i][j];
                let ss: f64 = (0..3).map(|k| s[i][k] * s[k][j]).sum();
                out[3 + i][3 + j] = self.inertia_cg[i][j] - m * ss;
            }
        }
        out
    }

    /// `M = M_RB + M_A` about the CO.
    pub fn mass_matrix(&self) -> [[f64; 6]; 6] {
        let rb = self.rigid_body_mass();
        std::array::from_fn(|i| std::array::from_fn(|j| rb[i][j] + self.added_mass[i][j]))
    }

    /// The roll restoring stiffness `W z_g - B z_b` [N m/rad] (the small-angle roll moment per
    /// radian at zero pitch).
    pub fn roll_stiffness(&self) -> f64 {
        self.weight() * self.r_g[2] - self.buoyancy * self.r_b[2]
    }

    /// Whether the parameters make a model that can be integrated, with a hint where not: a
    /// mass matrix that is symmetric positive definite, roll stability (unless
    /// `roll_unstable_ok`), fin limits within stall, positive time constants and rates, finite
    /// values, non-negative damping, a skew-symmetric `C_A` pattern.
    pub fn check(&self) -> Result<(), String> {
        let problems = self.problems();
        if problems.is_empty() {
            Ok(())
        } else {
            Err(problems
                .into_iter()
                .map(|(_, m)| m)
                .collect::<Vec<_>>()
                .join("; "))
        }
    }

    /// What [`SixDofParams::check`] finds, each with the key of the study's `[vehicle.six_dof]`
    /// table it is about (a coefficient, or the table of a group) and its message, whose hint
    /// follows `"; hint: "`.
    pub fn problems(&self) -> Vec<(String, String)> {
        let mut bad: Vec<(String, String)> = Vec::new();
        let mut finite = |name: &str, x: f64| {
            if !x.is_finite() {
                bad.push((
                    name.to_string(),
                    format!("{name} = {x} is not finite; hint: every coefficient must be a number"),
                ));
            }
        };
        finite("rho", self.rho);
        finite("gravity", self.gravity);
        finite("mass", self.mass);
        finite("buoyancy", self.buoyancy);
        self.inertia_cg
            .iter()
            .flatten()
            .for_each(|&x| finite("inertia_cg", x));
        self.r_g.iter().for_each(|&x| finite("r_g", x));
        self.r_b.iter().for_each(|&x| finite("r_b", x));
        self.added_mass
            .iter()
            .flatten()
            .for_each(|&x| finite("added_mass", x));
        self.coriolis_added
            .iter()
            .flatten()
            .for_each(|&x| finite("coriolis_added", x));
        finite("coriolis_rb", self.coriolis_rb);
        for (name, d) in [
            ("damping_linear", &self.damping_linear),
            ("damping_fade", &self.damping_fade),
            ("damping_quadratic", &self.damping_quadratic),
        ] {
            d.iter().for_each(|&x| finite(name, x));
        }
        let cf = &self.crossflow;
        for x in [cf.cd, cf.width, cf.x0, cf.dx] {
            finite("crossflow", x);
        }
        let h = &self.hull;
        for x in [h.area, h.cd0, h.cl_alpha, h.aspect, h.oswald, h.sway, h.arm] {
            finite("hull", x);
        }
        let p = &self.propeller;
        for x in [
            p.diameter,
            p.kt0,
            p.kt_j,
            p.kq0,
            p.kq_j,
            p.wake_factor,
            p.thrust_deduction,
            p.torque_scale,
            p.inflow_relative,
            p.actuator.limit,
            p.actuator.time_constant,
        ] {
            finite("propeller", x);
        }
        for (name, f) in [("rudder", &self.rudder), ("stern_plane", &self.stern_plane)] {
            for x in [
                f.area,
                f.cl_delta,
                f.cd_delta2,
                f.x,
                f.stall,
                f.inflow,
                f.actuator.limit,
                f.actuator.time_constant,
            ] {
                finite(name, x);
            }
        }
        finite("current_tilt", self.current_tilt);
        if !bad.is_empty() {
            return bad;
        }
        let mut errs: Vec<(String, String)> = Vec::new();
        let mut push = |key: &str, m: String| errs.push((key.to_string(), m));
        if !(self.rho > 0.0 && self.gravity > 0.0 && self.mass > 0.0 && self.buoyancy >= 0.0) {
            let key = if !(self.rho > 0.0) {
                "rho"
            } else if !(self.gravity > 0.0) {
                "gravity"
            } else if !(self.mass > 0.0) {
                "mass"
            } else {
                "buoyancy"
            };
            push(
                key,
                format!(
                    "rho = {}, gravity = {}, mass = {} must be > 0 and buoyancy = {} >= 0",
                    self.rho, self.gravity, self.mass, self.buoyancy
                ),
            );
        }
        // The mass matrix: symmetric, then positive definite (Cholesky).
        let m = self.mass_matrix();
        let scale = m.iter().flatten().fold(0.0f64, |a, &x| a.max(x.abs()));
        let asym = (0..6)
            .flat_map(|i| (0..i).map(move |j| (i, j)))
            .find(|&(i, j)| (m[i][j] - m[j][i]).abs() > 1e-9 * scale);
        if let Some((i, j)) = asym {
            push(
                "added_mass",
                format!(
                    "the mass matrix M = M_RB + M_A is not symmetric: M[{i}][{j}] = {} but \
                 M[{j}][{i}] = {}; hint: added_mass[{i}][{j}] and added_mass[{j}][{i}] are one \
                 coefficient (and inertia_cg must be symmetric)",
                    m[i][j], m[j][i]
                ),
            );
        } else if nalgebra::Matrix6::from_fn(|i, j| m[i][j])
            .cholesky()
            .is_none()
        {
            push(
                "added_mass",
                "the mass matrix M = M_RB + M_A is not positive definite; hint: a rigid-body \
                 mass or inertia and its added mass must sum to > 0 in every degree of freedom, \
                 and the couplings may not exceed the diagonal"
                    .into(),
            );
        }
        if !self.roll_unstable_ok && !(self.roll_stiffness() > 0.0) {
            push(
                "r_g",
                format!(
                    "the centre of gravity (z_g = {} m) is not below the centre of buoyancy \
                 (z_b = {} m): roll stiffness W z_g - B z_b = {:.4} N m/rad <= 0, no roll \
                 stability; hint: z points down, so z_g must exceed z_b (W/B-weighted); set \
                 roll_unstable_ok if this is meant",
                    self.r_g[2],
                    self.r_b[2],
                    self.roll_stiffness()
                ),
            );
        }
        for i in 0..6 {
            for j in 0..i {
                if self.coriolis_added[i][j] != self.coriolis_added[j][i] {
                    push(
                        "coriolis_added",
                        format!(
                        "coriolis_added[{i}][{j}] = {} differs from coriolis_added[{j}][{i}] = \
                         {}; hint: gain an entry and its mirror alike, or C_A stops being \
                         skew-symmetric and creates energy",
                        self.coriolis_added[i][j], self.coriolis_added[j][i]
                    ),
                    );
                }
            }
        }
        if self
            .damping_linear
            .iter()
            .chain(&self.damping_fade)
            .chain(&self.damping_quadratic)
            .any(|&d| d < 0.0)
        {
            let key = if self.damping_linear.iter().any(|&d| d < 0.0) {
                "damping_linear"
            } else if self.damping_fade.iter().any(|&d| d < 0.0) {
                "damping_fade"
            } else {
                "damping_quadratic"
            };
            push(
                key,
                "a damping coefficient or fade is negative; hint: damping_linear, damping_fade \
                 and damping_quadratic are >= 0"
                    .into(),
            );
        }
        if cf.cd < 0.0 || cf.width < 0.0 || !(cf.dx > 0.0) || (cf.cd > 0.0 && cf.strips == 0) {
            push(
                "crossflow",
                format!(
                "cross-flow drag: cd = {}, width = {}, dx = {}, strips = {}; hint: cd and width \
                 >= 0, dx > 0, at least one strip where cd > 0",
                cf.cd, cf.width, cf.dx, cf.strips
            ),
            );
        }
        if h.area < 0.0 || h.cd0 < 0.0 || !(h.aspect > 0.0) || !(h.oswald > 0.0) {
            push(
                "hull",
                format!(
                "hull lift: area = {}, cd0 = {}, aspect = {}, oswald = {}; hint: area, cd0 >= 0, \
                 aspect, oswald > 0",
                h.area, h.cd0, h.aspect, h.oswald
            ),
            );
        }
        let act = |name: &str, a: &Actuator<f64>, unit: &str, errs: &mut Vec<(String, String)>| {
            if !(a.limit > 0.0 && a.rate > 0.0 && a.time_constant > 0.0) {
                let key = if !(a.limit > 0.0) {
                    "limit"
                } else if !(a.rate > 0.0) {
                    "rate"
                } else {
                    "time_constant"
                };
                errs.push((
                    format!("{name}.{key}"),
                    format!(
                    "{name}: limit = {} {unit}, rate = {} {unit}/s, time constant = {} s; hint: \
                     all three > 0 (rate may be inf for none)",
                    a.limit, a.rate, a.time_constant
                ),
                ));
            }
        };
        act("propeller", &p.actuator, "rpm", &mut errs);
        if !(p.diameter > 0.0) {
            errs.push((
                "propeller.diameter".into(),
                format!("propeller diameter = {} m; hint: > 0", p.diameter),
            ));
        }
        for (name, f) in [("rudder", &self.rudder), ("stern_plane", &self.stern_plane)] {
            act(name, &f.actuator, "rad", &mut errs);
            if f.actuator.limit > f.stall {
                errs.push((
                    format!("{name}.limit"),
                    format!(
                    "{name} limit {:.2} deg is beyond its stall angle {:.2} deg; hint: the fin \
                     model is linear in the deflection, so limit its travel to <= stall",
                    f.actuator.limit.to_degrees(),
                    f.stall.to_degrees()
                ),
                ));
            }
            if f.area < 0.0 {
                errs.push((
                    format!("{name}.area"),
                    format!("{name} area = {} m^2; hint: >= 0", f.area),
                ));
            }
        }
        errs
    }
}

/// `clamp(x, lo, hi)` lane by lane (`lo <= hi`).
#[inline(always)]
fn clamp<T: Num>(x: T, lo: T, hi: T) -> T {
    T::select(x.lt(lo), lo, T::select(x.gt(hi), hi, x))
}

/// `-S(a)` as used by the Coriolis matrices: `[[0, a3, -a2], [-a3, 0, a1], [a2, -a1, 0]]`.
#[inline(always)]
fn minus_skew<T: Num>(a: [T; 3]) -> [[T; 3]; 3] {
    let z = T::zero();
    [[z, a[2], -a[1]], [-a[2], z, a[0]], [a[1], -a[0], z]]
}

/// The reference form of the Coriolis products (tests): `C(nu) nu` with the entry-wise gains
/// `gain`, for the Coriolis matrix of the symmetric `m`:
/// `C = [[0, -S(a1)], [-S(a1), -S(a2)]]`, `(a1, a2) = m nu` (Fossen 2021, Theorem 3.2), which is
/// skew-symmetric (so `nu^T C nu = 0`) for any `nu`.
#[inline(always)]
fn coriolis_times<T: Num>(m: &[[T; 6]; 6], gain: &[[T; 6]; 6], nu: &[T; 6]) -> [T; 6] {
    let a: [T; 6] = std::array::from_fn(|i| {
        let mut s = T::zero();
        for j in 0..6 {
            s += m[i][j] * nu[j];
        }
        s
    });
    let s1 = minus_skew([a[0], a[1], a[2]]);
    let s2 = minus_skew([a[3], a[4], a[5]]);
    let mut c = [[T::zero(); 6]; 6];
    for i in 0..3 {
        for j in 0..3 {
            c[i][3 + j] = s1[i][j];
            c[3 + i][j] = s1[i][j];
            c[3 + i][3 + j] = s2[i][j];
        }
    }
    std::array::from_fn(|i| {
        let mut s = T::zero();
        for j in 0..6 {
            s += gain[i][j] * c[i][j] * nu[j];
        }
        s
    })
}

/// `C(nu) nu` of [`coriolis_times`] with every gain 1, by cross products: with
/// `(a1, a2) = m nu`, `C nu = (nu2 x a1, nu1 x a1 + nu2 x a2)` (the same matrix, without
/// building it).
#[inline(always)]
fn coriolis_cross<T: Num>(m: &[[T; 6]; 6], nu: &[T; 6]) -> [T; 6] {
    let a: [T; 6] = std::array::from_fn(|i| {
        let mut s = T::zero();
        for j in 0..6 {
            s += m[i][j] * nu[j];
        }
        s
    });
    let cross = |u: [T; 3], v: [T; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let (a1, a2) = ([a[0], a[1], a[2]], [a[3], a[4], a[5]]);
    let (n1, n2) = ([nu[0], nu[1], nu[2]], [nu[3], nu[4], nu[5]]);
    let top = cross(n2, a1);
    let b1 = cross(n1, a1);
    let b2 = cross(n2, a2);
    [
        top[0],
        top[1],
        top[2],
        b1[0] + b2[0],
        b1[1] + b2[1],
        b1[2] + b2[2],
    ]
}

/// An actuator's state derivative for the command `cmd` and state `x` (see [`Actuator`]).
#[inline(always)]
fn actuator_rate<T: Num>(a: &Actuator<T>, cmd: T, x: T) -> T {
    let c = clamp(cmd, -a.limit, a.limit);
    let xs = clamp(x, -a.limit, a.limit);
    clamp((c - xs) / a.time_constant, -a.rate, a.rate)
}

/// The 6-DOF plant prepared for the lane type `T`: the parameters, the rigid-body and added
/// mass matrices and the inverse of their sum (computed once in `f64`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SixDof<T> {
    /// The parameters in the lane type.
    pub p: SixDofParams<T>,
    /// `M_RB` about the CO.
    pub m_rb: [[T; 6]; 6],
    /// `M_A` (symmetrised, `(M_A + M_A^T) / 2`).
    pub m_a: [[T; 6]; 6],
    /// `M^-1`, `M = M_RB + M_A`.
    pub m_inv: [[T; 6]; 6],
    /// `coriolis_rb`.
    rb_gain: T,
    /// Which terms the parameters switch off exactly (decided once in `f64`, so that an
    /// evaluation skips them: the same values, less work).
    skip: Skip,
}

/// The terms of [`SixDof::forces`] whose gain is exactly 0 (or whose angle is exactly the
/// attitude's), found once by [`SixDof::new`]: skipping one gives the value it would add (0),
/// without its transcendental functions.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Skip {
    /// `current_tilt`: 0 (yaw alone), 1 (the attitude's own angles) or another value.
    tilt: Tilt,
    /// `damping_fade[i] != 0`, and whether surge's and sway's fade are one value (one `exp`).
    fade: [bool; 6],
    fade_01_equal: bool,
    /// The fins' own transverse flow (`inflow != 0`): rudder, stern plane.
    fin_inflow: [bool; 2],
    /// Cross-flow drag in the horizontal plane (sway or yaw gain != 0), in the vertical (heave
    /// or pitch).
    crossflow_h: bool,
    crossflow_v: bool,
    /// Hull lift in sideslip (`hull.sway != 0`).
    hull_sway: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Tilt {
    Yaw,
    Full,
    Other,
}

/// `sin` and `cos` of the Euler angles of a state, computed once per evaluation.
#[derive(Debug, Clone, Copy)]
struct Trig<T> {
    sf: T,
    cf: T,
    st: T,
    ct: T,
    sp: T,
    cp: T,
}

impl<T: Num> Trig<T> {
    #[inline(always)]
    fn of(x: &[T; STATE_N]) -> Self {
        let (sf, cf) = x[3].sin_cos();
        let (st, ct) = x[4].sin_cos();
        let (sp, cp) = x[5].sin_cos();
        Trig {
            sf,
            cf,
            st,
            ct,
            sp,
            cp,
        }
    }
}

/// The forces and moments on the hull, split by their source (each `[X, Y, Z, K, M, N]` [N, N m],
/// on the right-hand side of `M nu_r_dot = ...`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forces<T> {
    pub propeller: [T; 6],
    pub fins: [T; 6],
    pub hull_lift: [T; 6],
    pub crossflow: [T; 6],
    /// `-C_RB(nu_r) nu_r - C_A(nu_r) nu_r`.
    pub coriolis: [T; 6],
    /// `-D(nu_r) nu_r`.
    pub damping: [T; 6],
    /// `-g(eta)`.
    pub restoring: [T; 6],
}

impl<T: Num> Forces<T> {
    /// What the propeller and fins deliver in the moment-input plant's inputs: `(tau_u [N],
    /// tau_q [N m], tau_r [N m])`, the surge force and the pitch and yaw moments of the
    /// actuators at the state the forces are of.
    #[inline]
    pub fn actuation(&self) -> [T; 3] {
        [self.propeller[0] + self.fins[0], self.fins[4], self.fins[5]]
    }
}

impl<T: Num> SixDof<T> {
    /// The plant of `p` in lane type `T`. Panics where the mass matrix is singular: call
    /// [`SixDofParams::check`] first.
    pub fn new(p: &SixDofParams<f64>) -> Self {
        let rb = p.rigid_body_mass();
        let ma: [[f64; 6]; 6] = std::array::from_fn(|i| {
            std::array::from_fn(|j| 0.5 * (p.added_mass[i][j] + p.added_mass[j][i]))
        });
        let m = nalgebra::Matrix6::from_fn(|i, j| rb[i][j] + ma[i][j]);
        let inv = m
            .try_inverse()
            .expect("a regular mass matrix (SixDofParams::check)");
        let c = |a: [[f64; 6]; 6]| a.map(|r| r.map(|x| T::c(x)));
        SixDof {
            p: p.map(T::c),
            m_rb: c(rb),
            m_a: c(ma),
            m_inv: c(std::array::from_fn(|i| {
                std::array::from_fn(|j| inv[(i, j)])
            })),
            rb_gain: T::c(p.coriolis_rb),
            skip: Skip {
                tilt: if p.current_tilt == 0.0 {
                    Tilt::Yaw
                } else if p.current_tilt == 1.0 {
                    Tilt::Full
                } else {
                    Tilt::Other
                },
                fade: p.damping_fade.map(|f| f != 0.0),
                fade_01_equal: p.damping_fade[0] == p.damping_fade[1],
                fin_inflow: [p.rudder.inflow != 0.0, p.stern_plane.inflow != 0.0],
                crossflow_h: p.crossflow.dofs[0] != 0.0 || p.crossflow.dofs[3] != 0.0,
                crossflow_v: p.crossflow.dofs[1] != 0.0 || p.crossflow.dofs[2] != 0.0,
                hull_sway: p.hull.sway != 0.0,
            },
        }
    }

    /// The current in the body frame and its derivative, `(nu_c, nu_c_dot)` [m/s, m/s^2], for
    /// the earth-frame current `v_c` [m/s] (constant) at the state `x`.
    #[inline]
    pub fn current_body(&self, x: &[T; STATE_N], v_c: &[T; 3]) -> ([T; 3], [T; 3]) {
        self.current_body_at(x, v_c, &Trig::of(x))
    }

    /// [`SixDof::current_body`] with the attitude's sines and cosines `a` known.
    #[inline(always)]
    fn current_body_at(&self, x: &[T; STATE_N], v_c: &[T; 3], a: &Trig<T>) -> ([T; 3], [T; 3]) {
        let k = self.p.current_tilt;
        let r = match self.skip.tilt {
            Tilt::Full => rzyx(a.sf, a.cf, a.st, a.ct, a.sp, a.cp),
            Tilt::Yaw => {
                let (z, o) = (T::zero(), T::one());
                [[a.cp, -a.sp, z], [a.sp, a.cp, z], [z, z, o]]
            }
            Tilt::Other => {
                let (sf, cf) = (k * x[3]).sin_cos();
                let (st, ct) = (k * x[4]).sin_cos();
                rzyx(sf, cf, st, ct, a.sp, a.cp)
            }
        };
        let nu_c: [T; 3] =
            std::array::from_fn(|i| r[0][i] * v_c[0] + r[1][i] * v_c[1] + r[2][i] * v_c[2]);
        let w = [k * x[NU + 3], k * x[NU + 4], x[NU + 5]];
        let dot = [
            w[2] * nu_c[1] - w[1] * nu_c[2],
            w[0] * nu_c[2] - w[2] * nu_c[0],
            w[1] * nu_c[0] - w[0] * nu_c[1],
        ];
        (nu_c, dot)
    }

    /// The forces and moments at state `x` for the relative velocity `nu_r`.
    #[inline]
    pub fn forces(&self, x: &[T; STATE_N], nu_r: &[T; 6], nu_c: &[T; 3]) -> Forces<T> {
        self.forces_at(x, nu_r, nu_c, &Trig::of(x))
    }

    /// [`SixDof::forces`] with the attitude's sines and cosines `a` known.
    #[inline(always)]
    fn forces_at(&self, x: &[T; STATE_N], nu_r: &[T; 6], nu_c: &[T; 3], a: &Trig<T>) -> Forces<T> {
        let p = &self.p;
        let skip = &self.skip;
        let z = T::zero();
        let half_rho = T::c(0.5) * p.rho;
        let [ur, vr, wr, _, qr, rr] = *nu_r;
        let ur2 = ur * ur;
        let speed_r2 = ur2 + vr * vr + wr * wr;
        let speed_r = speed_r2.sqrt();

        // Propeller.
        let pp = &p.propeller;
        let n = clamp(x[N_RPM], -pp.actuator.limit, pp.actuator.limit) * T::c(1.0 / 60.0);
        let k = pp.inflow_relative;
        let (ua, va, wa) = (
            x[NU] - k * nu_c[0],
            x[NU + 1] - k * nu_c[1],
            x[NU + 2] - k * nu_c[2],
        );
        let v_adv = pp.wake_factor * (ua * ua + va * va + wa * wa).sqrt();
        let nn = n.abs() * n;
        let forward = n.gt(z);
        let j_term = T::select(forward, v_adv / pp.diameter * n.abs(), z);
        let d2 = pp.diameter * pp.diameter;
        let d4 = d2 * d2;
        let thrust = p.rho * d4 * (pp.kt0 * nn + pp.kt_j * j_term);
        let torque = p.rho * d4 * pp.diameter * (pp.kq0 * nn + pp.kq_j * j_term);
        let propeller = [
            (T::one() - pp.thrust_deduction) * thrust,
            z,
            z,
            pp.torque_scale * torque,
            z,
            z,
        ];

        // Fins: the rudder in the horizontal plane, the stern planes in the vertical.
        let fin = |f: &Fin<T>, delta: T, transverse: T, inflow: bool| -> (T, T) {
            let d = clamp(delta, -f.actuator.limit, f.actuator.limit);
            let t = transverse;
            let d_e = if inflow {
                d + f.inflow * t.atan2(ur.abs())
            } else {
                d
            };
            let q = half_rho * (ur2 + t * t) * f.area;
            (-q * f.cl_delta * d_e, -q * f.cd_delta2 * d_e * d_e)
        };
        let (y_r, x_r) = fin(
            &p.rudder,
            x[DELTA_R],
            vr + p.rudder.inflow * p.rudder.x * rr,
            skip.fin_inflow[0],
        );
        let (z_s, x_s) = fin(
            &p.stern_plane,
            x[DELTA_S],
            wr - p.stern_plane.inflow * p.stern_plane.x * qr,
            skip.fin_inflow[1],
        );
        let fins = [
            x_r + x_s,
            y_r,
            z_s,
            z,
            -p.stern_plane.x * z_s,
            p.rudder.x * y_r,
        ];

        // Hull lift and drag.
        let h = &p.hull;
        // `sin` and `cos` of `atan2(y, u)` are `y / |(u, y)|` and `u / |(u, y)|` (both 0 at rest:
        // no flow, no lift).
        let unit = |y: T, u: T| -> (T, T) {
            let r2 = y * y + u * u;
            let flow = r2.gt(z);
            let inv = T::one() / r2.sqrt();
            (
                T::select(flow, y * inv, z),
                T::select(flow, u * inv, T::one()),
            )
        };
        let alpha = wr.atan2(ur);
        let (sa, ca) = unit(wr, ur);
        let (beta, sb, cb) = if skip.hull_sway {
            let (sb, cb) = unit(vr, ur);
            (vr.atan2(ur), sb, cb)
        } else {
            (z, z, T::one())
        };
        let q_h = half_rho * speed_r2 * h.area;
        let cl = h.cl_alpha * alpha;
        let cl_h = h.sway * h.cl_alpha * beta;
        let cd = h.cd0 + (cl * cl + cl_h * cl_h) / (T::pi() * h.oswald * h.aspect);
        let z_lift = -q_h * cl * ca;
        let y_lift = -q_h * cl_h * cb;
        let hull_lift = [
            q_h * (-cd * ca + cl * sa + cl_h * sb),
            y_lift,
            -q_h * cd * sa + z_lift,
            z,
            -h.arm * z_lift,
            h.arm * y_lift,
        ];

        // Cross-flow drag by strips.
        let cf = &p.crossflow;
        let kc = half_rho * cf.width * cf.cd * cf.dx;
        let (mut yh, mut nh, mut zh, mut mh) = (z, z, z, z);
        if skip.crossflow_h {
            for i in 0..cf.strips {
                let xi = cf.x0 + T::c(i as f64) * cf.dx;
                let sv = vr + xi * rr;
                let fy = sv.abs() * sv;
                yh += fy;
                nh += xi * fy;
            }
        }
        if skip.crossflow_v {
            for i in 0..cf.strips {
                let xi = cf.x0 + T::c(i as f64) * cf.dx;
                let sw = wr - xi * qr;
                let fz = sw.abs() * sw;
                zh += fz;
                mh += xi * fz;
            }
        }
        let crossflow = [
            z,
            -kc * cf.dofs[0] * yh,
            -kc * cf.dofs[1] * zh,
            z,
            kc * cf.dofs[2] * mh,
            -kc * cf.dofs[3] * nh,
        ];

        // Coriolis and centripetal forces.
        let crb = coriolis_cross(&self.m_rb, nu_r).map(|c| self.rb_gain * c);
        let ca_ = coriolis_times(&self.m_a, &p.coriolis_added, nu_r);
        let coriolis: [T; 6] = std::array::from_fn(|i| -(crb[i] + ca_[i]));

        // Damping: faded linear plus quadratic.
        let fade0 = if skip.fade[0] {
            (-p.damping_fade[0] * speed_r).exp()
        } else {
            T::one()
        };
        let damping: [T; 6] = std::array::from_fn(|i| {
            let fade = if !skip.fade[i] {
                T::one()
            } else if i == 0 || (i == 1 && skip.fade_01_equal) {
                fade0
            } else {
                (-p.damping_fade[i] * speed_r).exp()
            };
            let lin = p.damping_linear[i] * fade;
            -(lin + p.damping_quadratic[i] * nu_r[i].abs()) * nu_r[i]
        });

        // Restoring forces g(eta) (Fossen 2021, eq. 4.6).
        let (sf, cf_, st, ct) = (a.sf, a.cf, a.st, a.ct);
        let w = p.mass * p.gravity;
        let b = p.buoyancy;
        let wb = w - b;
        let g_m: [T; 3] = std::array::from_fn(|i| p.r_g[i] * w - p.r_b[i] * b);
        let restoring = [
            -(wb * st),
            wb * ct * sf,
            wb * ct * cf_,
            g_m[1] * ct * cf_ - g_m[2] * ct * sf,
            -(g_m[2] * st + g_m[0] * ct * cf_),
            g_m[0] * ct * sf + g_m[1] * st,
        ];
        Forces {
            propeller,
            fins,
            hull_lift,
            crossflow,
            coriolis,
            damping,
            restoring,
        }
    }

    /// The state derivative at `x` for the commands `cmd = (delta_r_c [rad], delta_s_c [rad],
    /// n_c [rpm])` in the earth-frame current `v_c` [m/s] (NED, constant).
    #[inline]
    pub fn derivatives(&self, x: &[T; STATE_N], cmd: &[T; 3], v_c: &[T; 3]) -> [T; STATE_N] {
        self.derivatives_forces(x, cmd, v_c).0
    }

    /// [`SixDof::derivatives`] with the forces and moments it summed.
    #[inline]
    pub fn derivatives_forces(
        &self,
        x: &[T; STATE_N],
        cmd: &[T; 3],
        v_c: &[T; 3],
    ) -> ([T; STATE_N], Forces<T>) {
        self.derivatives_with(x, cmd, v_c, |f| *f)
    }

    /// [`SixDof::derivatives`] with what the propeller and fins deliver,
    /// [`Forces::actuation`] (the closed loop's step: no copy of the whole [`Forces`]).
    #[inline(always)]
    pub fn derivatives_actuation(
        &self,
        x: &[T; STATE_N],
        cmd: &[T; 3],
        v_c: &[T; 3],
    ) -> ([T; STATE_N], [T; 3]) {
        self.derivatives_with(x, cmd, v_c, Forces::actuation)
    }

    /// The derivative and `keep` of the forces it summed.
    #[inline(always)]
    fn derivatives_with<R>(
        &self,
        x: &[T; STATE_N],
        cmd: &[T; 3],
        v_c: &[T; 3],
        keep: impl FnOnce(&Forces<T>) -> R,
    ) -> ([T; STATE_N], R) {
        let p = &self.p;
        let a = Trig::of(x);
        let (nu_c, nu_c_dot) = self.current_body_at(x, v_c, &a);
        let nu: [T; 6] = std::array::from_fn(|i| x[NU + i]);
        let nu_r: [T; 6] = std::array::from_fn(|i| if i < 3 { nu[i] - nu_c[i] } else { nu[i] });
        let f = self.forces_at(x, &nu_r, &nu_c, &a);
        let tau: [T; 6] = std::array::from_fn(|i| {
            f.propeller[i]
                + f.fins[i]
                + f.hull_lift[i]
                + f.crossflow[i]
                + f.coriolis[i]
                + f.damping[i]
                + f.restoring[i]
        });
        let mut out = [T::zero(); STATE_N];
        for i in 0..6 {
            let mut s = T::zero();
            for (&m, &t) in self.m_inv[i].iter().zip(&tau) {
                s += m * t;
            }
            out[NU + i] = if i < 3 { nu_c_dot[i] + s } else { s };
        }
        // Kinematics: eta_dot = [R(Theta) nu_1; T(Theta) nu_2], the velocities over ground.
        let (sf, cf, st, ct) = (a.sf, a.cf, a.st, a.ct);
        let r = rzyx(sf, cf, st, ct, a.sp, a.cp);
        for i in 0..3 {
            out[i] = r[i][0] * nu[0] + r[i][1] * nu[1] + r[i][2] * nu[2];
        }
        let tt = st / ct;
        out[3] = nu[3] + sf * tt * nu[4] + cf * tt * nu[5];
        out[4] = cf * nu[4] - sf * nu[5];
        out[5] = (sf * nu[4] + cf * nu[5]) / ct;
        out[N_RPM] = actuator_rate(&p.propeller.actuator, cmd[2], x[N_RPM]);
        out[DELTA_R] = actuator_rate(&p.rudder.actuator, cmd[0], x[DELTA_R]);
        out[DELTA_S] = actuator_rate(&p.stern_plane.actuator, cmd[1], x[DELTA_S]);
        (out, keep(&f))
    }

    /// One classical RK4 step of `h` [s] with the commands and the current held over it (for
    /// checking the model; the project's integrator is `src/sim`'s).
    pub fn rk4_step(&self, x: &[T; STATE_N], cmd: &[T; 3], v_c: &[T; 3], h: T) -> [T; STATE_N] {
        let half = T::c(0.5) * h;
        let add = |a: &[T; STATE_N], k: &[T; STATE_N], s: T| -> [T; STATE_N] {
            std::array::from_fn(|i| a[i] + s * k[i])
        };
        let k1 = self.derivatives(x, cmd, v_c);
        let k2 = self.derivatives(&add(x, &k1, half), cmd, v_c);
        let k3 = self.derivatives(&add(x, &k2, half), cmd, v_c);
        let k4 = self.derivatives(&add(x, &k3, h), cmd, v_c);
        let sixth = h / T::c(6.0);
        std::array::from_fn(|i| x[i] + sixth * (k1[i] + T::c(2.0) * (k2[i] + k3[i]) + k4[i]))
    }

    /// Kinetic energy `nu_r^T M nu_r / 2` [J] of the relative velocity `nu_r`.
    pub fn kinetic_energy(&self, nu_r: &[T; 6]) -> T {
        let mut e = T::zero();
        for i in 0..6 {
            for j in 0..6 {
                e += nu_r[i] * (self.m_rb[i][j] + self.m_a[i][j]) * nu_r[j];
            }
        }
        T::c(0.5) * e
    }
}

/// What the actuators are asked for to deliver a controller's demand ([`SixDof::allocate`]),
/// and what they then deliver.
#[derive(Debug, Clone, Copy)]
pub struct Allocation<T: Num> {
    /// The commands `(delta_r_c [rad], delta_s_c [rad], n_c [rpm])`, within the actuators'
    /// limits (the order of [`SixDof::derivatives`]'s `cmd`).
    pub cmd: [T; 3],
    /// `(tau_u [N], tau_q [N m], tau_r [N m])` the fins and propeller give at those commands,
    /// at the allocation's flow: the demand where no actuator saturates.
    pub delivered: [T; 3],
    /// Per input `(tau_u, tau_q, tau_r)`: the lanes where the command that delivers the demand
    /// lies beyond its actuator's limit (the propeller's rpm, the stern planes', the rudder's
    /// deflection) and was clamped to it.
    pub saturated: [T::Mask; 3],
}

impl<T: Num> SixDof<T> {
    /// The fin deflections and propeller speed that deliver the demand `(tau_u [N], tau_q [N m],
    /// tau_r [N m])` of a controller designed for the moment-input plant, at the measured surge
    /// speed `u` [m/s]: the inverse of the fin and propeller models of [`SixDof::forces`] in
    /// straight flow (no sway, heave or rotation at the fins, the advance speed `wake_factor |u|`),
    /// each command clamped to its actuator's limit.
    /// - **Rudder** (yaw): `N = x_r Y_r = -x_r q_r C_L delta_r` with `q_r = rho u^2 A_r / 2`, so
    ///   `delta_r = -tau_r / (x_r q_r C_L)`; the stern planes (pitch) likewise with
    ///   `M = -x_s Z_s`, `delta_s = tau_q / (x_s q_s C_L)`. Without flow (`q = 0`) a fin has no
    ///   authority: it goes to its limit on the side of the demand (0 for none).
    /// - **Propeller** (surge): the thrust that leaves `tau_u` after the fins' drag at their
    ///   clamped deflections, `T = (tau_u - X_fins) / (1 - t)`, from
    ///   `T = rho D^4 (K_T0 |n| n + K_TJ (V_a / D) |n|)` (`n` [1/s]): for `T >= 0` the positive
    ///   root of that quadratic, for `T < 0` `n = -sqrt(-T / (rho D^4 K_T0))` (the `J` terms are
    ///   dropped astern, as in the model); `n_c = 60 n` clamped.
    ///
    /// `delivered` is the forward model at the clamped commands and the same flow, so a demand
    /// within reach is delivered to rounding and a saturated one shows what is left of it.
    #[inline(always)]
    pub fn allocate(&self, demand: &[T; 3], u: T) -> Allocation<T> {
        let p = &self.p;
        let z = T::zero();
        let q_dyn = T::c(0.5) * p.rho * u * u;
        // Fin `f` for the moment `m = gain * delta` (gain = -x C_L q for the rudder's yaw,
        // x C_L q for the stern planes' pitch).
        let fin = |f: &Fin<T>, gain: T, m: T| -> (T, T::Mask) {
            let lim = f.actuator.limit;
            let ok = gain.abs().gt(T::c(1e-300));
            let free = m / T::select(ok, gain, T::one());
            let side = T::select(m.gt(z), lim, T::select(m.lt(z), -lim, z));
            let stalled = T::select(gain.lt(z), -side, side);
            let want = T::select(ok, free, stalled);
            let beyond = want.abs().gt(lim) | (!ok & !m.eq_mask(z));
            (clamp(want, -lim, lim), beyond)
        };
        let g_r = -p.rudder.x * p.rudder.cl_delta * q_dyn * p.rudder.area;
        let g_s = p.stern_plane.x * p.stern_plane.cl_delta * q_dyn * p.stern_plane.area;
        let (d_r, sat_r) = fin(&p.rudder, g_r, demand[2]);
        let (d_s, sat_s) = fin(&p.stern_plane, g_s, demand[1]);
        let drag = |f: &Fin<T>, d: T| -q_dyn * f.area * f.cd_delta2 * d * d;
        let x_fins = drag(&p.rudder, d_r) + drag(&p.stern_plane, d_s);
        let pp = &p.propeller;
        let d2 = pp.diameter * pp.diameter;
        let k = p.rho * d2 * d2;
        let thrust = (demand[0] - x_fins) / (T::one() - pp.thrust_deduction);
        let b = pp.kt_j * pp.wake_factor * u.abs() / pp.diameter;
        let a = pp.kt0;
        let c = thrust / k;
        let ahead = (-b + (b * b + T::c(4.0) * a * c).sqrt()) / (T::c(2.0) * a);
        let astern = -(-c / a).sqrt();
        let n = T::select(thrust.lt(z), astern, ahead);
        let rpm_free = T::c(60.0) * n;
        let sat_u = rpm_free.abs().gt(pp.actuator.limit);
        let rpm = clamp(rpm_free, -pp.actuator.limit, pp.actuator.limit);
        // The forward model at the clamped commands.
        let n = rpm * T::c(1.0 / 60.0);
        let j = T::select(n.gt(z), b * n.abs(), z);
        let thrust = k * (a * n.abs() * n + j);
        Allocation {
            cmd: [d_r, d_s, rpm],
            delivered: [
                (T::one() - pp.thrust_deduction) * thrust + x_fins,
                g_s * d_s,
                g_r * d_r,
            ],
            saturated: [sat_u, sat_s, sat_r],
        }
    }
}

/// The zyx rotation matrix `R(phi, theta, psi)` (body to NED) from the sines and cosines.
#[inline(always)]
fn rzyx<T: Num>(sf: T, cf: T, st: T, ct: T, sp: T, cp: T) -> [[T; 3]; 3] {
    [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ]
}

/// Speed over ground `|nu_1|` [m/s] of a scalar state.
pub fn speed<T: Real>(x: &[T; STATE_N]) -> f64 {
    let [u, v, w] = [x[NU], x[NU + 1], x[NU + 2]].map(|c| c.to_f64());
    (u * u + v * v + w * w).sqrt()
}

#[cfg(test)]
mod tests {

    /// The allocation is the inverse of the fin and propeller models of `forces` in straight
    /// flow: demands within reach come back from `forces` at the allocated actuator states to
    /// 1e-9 relative (surge, pitch and yaw), in every direction and at three speeds; a demand
    /// beyond a fin's authority leaves it at its limit and delivers less, with the same sign;
    /// without flow the fins go to their limits on the demand's side; astern thrust comes from a
    /// negative rpm.
    #[test]
    fn allocation_inverts_the_fins_and_the_propeller() {
        let p = SixDofParams::remus100_fossen();
        let plant = SixDof::<f64>::new(&p);
        // The most pitch and yaw moment the fins give at speed `u` [N m].
        let reach = |f: &Fin<f64>, u: f64| {
            0.5 * p.rho * u * u * f.area * f.cl_delta * f.x.abs() * f.actuator.limit
        };
        for u in [0.8, 1.5, 2.5] {
            let (m, n) = (reach(&p.stern_plane, u), reach(&p.rudder, u));
            for demand in [
                [10.0, 0.5 * m, -0.4 * n],
                [5.0, -0.9 * m, 0.9 * n],
                [2.0, 0.0, 0.0],
                [-2.0, 0.2 * m, 0.3 * n],
            ] {
                let al = plant.allocate(&demand, u);
                let mut x = [0.0; STATE_N];
                x[NU] = u;
                x[DELTA_R] = al.cmd[0];
                x[DELTA_S] = al.cmd[1];
                x[N_RPM] = al.cmd[2];
                let nu_r = [u, 0.0, 0.0, 0.0, 0.0, 0.0];
                let f = plant.forces(&x, &nu_r, &[0.0; 3]);
                let got = [f.propeller[0] + f.fins[0], f.fins[4], f.fins[5]];
                let within = al.cmd[0].abs() < p.rudder.actuator.limit
                    && al.cmd[1].abs() < p.stern_plane.actuator.limit
                    && al.cmd[2].abs() < p.propeller.actuator.limit;
                assert!(within, "u {u} {demand:?}: {:?}", al.cmd);
                for k in 0..3 {
                    let tol = 1e-9 * demand[k].abs().max(1.0);
                    assert!(
                        (got[k] - demand[k]).abs() <= tol,
                        "u {u} {demand:?} {k}: {got:?}"
                    );
                    assert!((al.delivered[k] - got[k]).abs() <= tol, "{k}");
                }
                assert_eq!(al.cmd[2] < 0.0, demand[0] < 0.0 && al.delivered[0] < 0.0);
            }
        }
        // Beyond the rudder's authority: at its limit, less yaw moment, same sign.
        let big = 3.0 * reach(&p.rudder, 1.0);
        let al = plant.allocate(&[5.0, 0.0, big], 1.0);
        assert_eq!(al.cmd[0].abs(), p.rudder.actuator.limit);
        assert!(al.delivered[2] > 0.0 && al.delivered[2] < big);
        assert!((al.delivered[2] - reach(&p.rudder, 1.0)).abs() < 1e-12 * big);
        // No flow, no authority: the fins go to their limits on the demand's side.
        let al = plant.allocate(&[0.0, 1.0, -1.0], 0.0);
        let still = plant.allocate(&[0.0, 0.0, 0.0], 0.0);
        assert_eq!(al.cmd[1].abs(), p.stern_plane.actuator.limit);
        assert_eq!(al.cmd[0].abs(), p.rudder.actuator.limit);
        assert_eq!((still.cmd[0], still.cmd[1]), (0.0, 0.0));
        assert_eq!((al.delivered[1], al.delivered[2]), (0.0, 0.0));
    }

    /// The allocation in a SIMD pack equals the scalar one lane by lane.
    #[test]
    fn allocation_in_packs_equals_scalars() {
        use crate::real::lanes::PackF64;
        let p = SixDofParams::remus100_fossen();
        let s = SixDof::<f64>::new(&p);
        let v = SixDof::<PackF64>::new(&p);
        let lanes = PackF64::LANES;
        let dem = |i: usize| [3.0 + i as f64, 0.3 - 0.1 * i as f64, 0.2 * i as f64 - 0.5];
        let us = |i: usize| 0.5 + 0.3 * i as f64;
        let pack = v.allocate(
            &std::array::from_fn(|k| crate::real::lanes::from_fn(|i| dem(i)[k])),
            crate::real::lanes::from_fn(us),
        );
        for i in 0..lanes {
            let one = s.allocate(&dem(i), us(i));
            for k in 0..3 {
                assert_eq!(
                    pack.cmd[k].lane(i).to_bits(),
                    one.cmd[k].to_bits(),
                    "{i} {k}"
                );
                assert_eq!(
                    pack.delivered[k].lane(i).to_bits(),
                    one.delivered[k].to_bits()
                );
            }
        }
    }

    use super::*;
    use crate::real::lanes::{from_fn, PackF32, PackF64};
    use std::f64::consts::PI;

    const D2R: f64 = PI / 180.0;
    /// The reference files' row spacing [s] (bench/fossen/remus100_reference.py, `EVERY`).
    const EVERY: f64 = 0.5;
    /// Their two step sizes [s] (`STEPS`).
    const H_COARSE: f64 = 0.01;
    const H_FINE: f64 = 0.005;

    /// One open-loop case of bench/fossen/remus100_reference.py (`CASES`), restated.
    struct Case {
        name: &'static str,
        duration: f64,
        /// Current speed [m/s] and direction [deg].
        current: (f64, f64),
        /// (rudder [rad], stern plane [rad], propeller [rpm]) at time t [s].
        cmd: fn(f64) -> [f64; 3],
    }

    fn cases() -> Vec<Case> {
        vec![
            Case {
                name: "rpm_step",
                duration: 60.0,
                current: (0.0, 0.0),
                cmd: |_| [0.0, 0.0, 1525.0],
            },
            Case {
                name: "rudder_step",
                duration: 80.0,
                current: (0.0, 0.0),
                cmd: |t| [if t >= 30.0 - 1e-9 { 5.0 * D2R } else { 0.0 }, 0.0, 1525.0],
            },
            Case {
                name: "stern_step",
                duration: 60.0,
                current: (0.0, 0.0),
                cmd: |t| [0.0, if t >= 20.0 - 1e-9 { -5.0 * D2R } else { 0.0 }, 1525.0],
            },
            Case {
                name: "constant_current",
                duration: 60.0,
                current: (0.4, 45.0),
                cmd: |_| [-3.0 * D2R, 4.0 * D2R, 1200.0],
            },
        ]
    }

    /// The rows of one reference file: t, eta (6), nu (6), actuators (3), commands (3).
    fn read_csv(name: &str) -> Vec<[f64; 19]> {
        let path = format!("{}/tests/data/fossen/{name}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{path}: {e} (bench/fossen/README.md regenerates it)"));
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let header = lines.next().expect("a header");
        assert!(header.starts_with("t,x,y,z,phi,theta,psi,u,v,w,p,q,r,delta_r,delta_s,n"));
        lines
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|c| c.parse().expect("a number")).collect();
                v.try_into().expect("19 columns")
            })
            .collect()
    }

    fn plant() -> SixDof<f64> {
        let p = SixDofParams::remus100_fossen();
        p.check().expect("the anchor's parameters are valid");
        SixDof::new(&p)
    }

    /// Integrates `case` from rest with RK4 of step `h`; the state at every multiple of `every`.
    fn run_case(plant: &SixDof<f64>, case: &Case, h: f64, every: f64) -> Vec<[f64; STATE_N]> {
        let (vs, dir) = case.current;
        let vc = [vs * (dir * D2R).cos(), vs * (dir * D2R).sin(), 0.0];
        let per = (every / h).round() as usize;
        let steps = (case.duration / h).round() as usize;
        let mut x = [0.0; STATE_N];
        let mut out = vec![x];
        for k in 0..steps {
            x = plant.rk4_step(&x, &(case.cmd)(k as f64 * h), &vc, h);
            if (k + 1) % per == 0 {
                out.push(x);
            }
        }
        out
    }

    const STATE_NAMES: [&str; STATE_N] = [
        "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r", "n", "delta_r",
        "delta_s",
    ];

    /// The file's column of state `j` (the files order the actuators delta_r, delta_s, n).
    fn col(j: usize) -> usize {
        match j {
            N_RPM => 15,
            DELTA_R => 13,
            DELTA_S => 14,
            _ => 1 + j,
        }
    }

    /// auvmc's 6-DOF plant with `remus100_fossen()` against every state of Fossen's simulator
    /// (bench/fossen), over each whole run, held to that simulator's own Euler floor.
    ///
    /// The tolerance: their loop is (semi-implicit) forward Euler, first order, so its output at
    /// step `h` is `x(t) + e(t) h + O(h^2)`; the script shows the order (per state, the largest
    /// difference of the `h` and `h/2` runs is 1.91 to 2.17 times that of `h/2` and `h/4`).
    /// Hence the fine file's error is `e h_f ~= x_coarse - x_fine`: per state, its largest
    /// magnitude over the run, `floor_j = max_t |x_coarse - x_fine|`, is the Euler floor (at
    /// `h_f = 0.005 s`: 1.2 cm in x, 2.6 mm/s in u, 4e-5 rad in roll, 1.4 rpm in n, ...). auvmc
    /// integrates the same ODE with RK4 at 0.005 s (its own error, the change from a 0.01 s step,
    /// must stay below 1% of the floor; measured below 1e-4 of it), so its distance from the
    /// fine file is the fine file's Euler error: `max_t |x_auvmc - x_fine| <= 1.15 floor_j`. The
    /// 15%: the ratios' spread about 2 puts the fine file's error within about 10% of the floor,
    /// plus margin (measured 0.90 to 1.07 floors); a wrong coefficient or a missing term lands
    /// far above it (`each_anchor_departure_is_needed_to_match`: > 3 floors). Tighter still, the
    /// Richardson extrapolation `2 x_fine - x_coarse` removes the first-order error, and auvmc
    /// must be within 0.2 floor_j of it (measured at most 0.10). States identically 0 in a case
    /// (a fin not moved) must be 0 to 1e-12. Their vehicle has no surface model: in
    /// `stern_step` it climbs out of the water (z < 0 from t = 23 s, -32.6 m at 60 s) and the
    /// comparison runs on as it is.
    #[test]
    fn matches_the_python_vehicle_simulator() {
        let plant = plant();
        let mut report = String::new();
        let mut failed = Vec::new();
        for case in cases() {
            let coarse = read_csv(&format!("{}_h{H_COARSE}.csv", case.name));
            let fine = read_csv(&format!("{}_h{H_FINE}.csv", case.name));
            let ours = run_case(&plant, &case, 0.005, EVERY);
            let ours_2h = run_case(&plant, &case, 0.01, EVERY);
            let rows = (case.duration / EVERY).round() as usize + 1;
            assert_eq!((coarse.len(), fine.len(), ours.len()), (rows, rows, rows));
            for k in 0..rows {
                let t = k as f64 * EVERY;
                assert!((coarse[k][0] - t).abs() < 1e-9 && (fine[k][0] - t).abs() < 1e-9);
                let c = (case.cmd)(t);
                for (i, f) in [16, 17, 18].into_iter().enumerate() {
                    assert!(
                        (fine[k][f] - c[i]).abs() < 1e-12,
                        "{} command at {t}",
                        case.name
                    );
                }
            }
            report += &format!("{}:\n", case.name);
            for j in 0..STATE_N {
                let cj = col(j);
                let max = |f: &dyn Fn(usize) -> f64| (0..rows).map(f).fold(0.0, f64::max);
                let floor = max(&|k| (coarse[k][cj] - fine[k][cj]).abs());
                let dev = max(&|k| (ours[k][j] - fine[k][cj]).abs());
                let rich = max(&|k| (ours[k][j] - (2.0 * fine[k][cj] - coarse[k][cj])).abs());
                let own = max(&|k| (ours[k][j] - ours_2h[k][j]).abs());
                report += &format!(
                    "  {:8} floor {floor:10.3e}  |auvmc-fine| {dev:10.3e} ({:5.3} floor)  \
                     |auvmc-richardson| {rich:10.3e} ({:6.4} floor)  rk4 h/2h {own:9.2e}\n",
                    STATE_NAMES[j],
                    dev / floor,
                    rich / floor
                );
                let ok = if floor == 0.0 {
                    dev < 1e-12
                } else {
                    dev <= 1.15 * floor && rich <= 0.2 * floor && own <= 0.01 * floor
                };
                if !ok {
                    failed.push(format!("{} {}", case.name, STATE_NAMES[j]));
                }
            }
        }
        eprintln!("{report}");
        assert!(
            failed.is_empty(),
            "beyond the Euler floor: {failed:?}\n{report}"
        );
    }

    /// The largest `max_t |x_auvmc - x_fine| / floor` over the states of `case` (states with a
    /// zero floor skipped), and the state's name.
    fn worst(plant: &SixDof<f64>, case: &Case) -> (f64, &'static str) {
        let coarse = read_csv(&format!("{}_h{H_COARSE}.csv", case.name));
        let fine = read_csv(&format!("{}_h{H_FINE}.csv", case.name));
        let ours = run_case(plant, case, 0.01, EVERY);
        let mut out = (0.0, "");
        for j in 0..STATE_N {
            let cj = col(j);
            let max = |f: &dyn Fn(usize) -> f64| (0..fine.len()).map(f).fold(0.0, f64::max);
            let floor = max(&|k| (coarse[k][cj] - fine[k][cj]).abs());
            let dev = max(&|k| (ours[k][j] - fine[k][cj]).abs());
            if floor > 0.0 && dev / floor > out.0 {
                out = (dev / floor, STATE_NAMES[j]);
            }
        }
        out
    }

    /// Every departure of the anchor from the textbook form is needed: set back to its textbook
    /// value (or the docstring's reading, for the mass), each alone takes the comparison above
    /// the tolerance of `matches_the_python_vehicle_simulator` by far (> 3 floors) in the case
    /// it acts in. So each parameter really carries its departure, and the comparison sees it.
    #[test]
    fn each_anchor_departure_is_needed_to_match() {
        type Edit = fn(&mut SixDofParams);
        let departures: [(&str, &str, Edit); 11] = [
            ("Munk terms kept", "rudder_step", |p| {
                p.coriolis_added = [[1.0; 6]; 6]
            }),
            ("no damping fade", "rpm_step", |p| p.damping_fade = [0.0; 6]),
            ("cross-flow in heave and pitch", "stern_step", |p| {
                p.crossflow.dofs = [1.0; 4]
            }),
            ("midpoint cross-flow strips", "rudder_step", |p| {
                p.crossflow.strips = 20;
                p.crossflow.x0 += p.crossflow.dx / 2.0;
            }),
            ("hull lift in sway", "rudder_step", |p| p.hull.sway = 1.0),
            ("hull lift moment", "stern_step", |p| p.hull.arm = 0.2),
            ("full propeller torque", "rpm_step", |p| {
                p.propeller.torque_scale = 1.0
            }),
            ("advance speed through the water", "constant_current", |p| {
                p.propeller.inflow_relative = 1.0
            }),
            ("fin inflow", "rudder_step", |p| {
                p.rudder.inflow = 1.0;
                p.stern_plane.inflow = 1.0;
            }),
            (
                "current rotated by roll and pitch too",
                "constant_current",
                |p| p.current_tilt = 1.0,
            ),
            ("mass 31.9 kg", "rpm_step", |p| p.mass = 31.9),
        ];
        let all = cases();
        let anchor = plant();
        for c in &all {
            assert!(worst(&anchor, c).0 <= 1.15, "{}", c.name);
        }
        for (what, case, edit) in departures {
            let mut p = SixDofParams::remus100_fossen();
            edit(&mut p);
            p.check().unwrap();
            let c = all.iter().find(|c| c.name == case).unwrap();
            let (ratio, state) = worst(&SixDof::new(&p), c);
            eprintln!("{what}: {case} {ratio:.1} floors ({state})");
            assert!(
                ratio > 3.0,
                "{what}: {case} still within {ratio:.2} floors ({state})"
            );
        }
    }

    /// The issue's first check: at 1525 rpm from rest the anchor REMUS settles at about 2.55 m/s
    /// with about 1 degree of roll (the propeller torque / 10 against the roll stiffness
    /// W z_g). Settled: speed and roll changed by < 1e-5 over the last 10 s; and the roll is
    /// the closed form `sin(phi) = K_p / (W z_g cos(theta))` of the propeller moment `K_p` at the
    /// final state to 1e-6.
    #[test]
    fn settles_at_2_55_m_per_s_and_1_degree_of_roll() {
        let plant = plant();
        let case = &cases()[0];
        let xs = run_case(&plant, case, 0.01, 10.0);
        let (last, before) = (xs[xs.len() - 1], xs[xs.len() - 2]);
        let speed_ = speed(&last);
        let roll = last[3] / D2R;
        eprintln!(
            "1525 rpm: {speed_:.4} m/s, roll {roll:.4} deg, pitch {:.4} deg",
            last[4] / D2R
        );
        assert!((speed_ - 2.55).abs() < 0.01, "speed {speed_}");
        assert!((roll - 1.0).abs() < 0.05, "roll {roll} deg");
        assert!((speed_ - speed(&before)).abs() < 1e-5);
        assert!((last[3] - before[3]).abs() < 1e-5);
        let p = SixDofParams::remus100_fossen();
        let nu: [f64; 6] = std::array::from_fn(|i| last[NU + i]);
        let k_p = plant.forces(&last, &nu, &[0.0; 3]).propeller[3];
        let want = k_p / (p.roll_stiffness() * last[4].cos());
        assert!(
            (last[3].sin() - want).abs() < 1e-6,
            "{} vs {want}",
            last[3].sin()
        );
    }

    /// A constant-rpm surge to its steady speed against the closed form of thrust = drag. With
    /// the linear damping not faded (`damping_fade = 0`), fins at 0 and the rpm state at its
    /// command, the steady surge balance is the quadratic
    /// `(rho S C_D0 / 2) u^2 + d_11 u = (1 - t) rho D^4 (K_T0 n^2 + K_TJ (w_f u / D) n)` whose
    /// positive root is the speed; simulated 40 s (the surge time constant is about 0.6 s), u
    /// must equal it to 1e-6 relative at three rpm values.
    #[test]
    fn constant_rpm_surge_reaches_the_closed_form_speed() {
        let mut p = SixDofParams::remus100_fossen();
        p.damping_fade = [0.0; 6];
        let plant = SixDof::new(&p);
        for rpm in [500.0, 1000.0, 1525.0] {
            let n = rpm / 60.0;
            let pp = &p.propeller;
            let a = 0.5 * p.rho * p.hull.area * p.hull.cd0;
            let k = (1.0 - pp.thrust_deduction) * p.rho * pp.diameter.powi(4);
            let b = p.damping_linear[0] - k * pp.kt_j * pp.wake_factor * n / pp.diameter;
            let c = k * pp.kt0 * n * n;
            let u_star = (-b + (b * b + 4.0 * a * c).sqrt()) / (2.0 * a);
            let mut x = [0.0; STATE_N];
            x[N_RPM] = rpm;
            for _ in 0..4000 {
                x = plant.rk4_step(&x, &[0.0, 0.0, rpm], &[0.0; 3], 0.01);
            }
            let rel = (x[NU] - u_star).abs() / u_star;
            eprintln!(
                "{rpm} rpm: u = {:.6} m/s, closed form {u_star:.6} ({rel:.1e})",
                x[NU]
            );
            assert!(rel < 1e-6, "{rpm} rpm: {} vs {u_star}", x[NU]);
        }
    }

    /// The linearisation about rest that the roll test uses, `d nu_dot / d (nu, phi, theta) =
    /// -M^-1 [D_l, K e_4, K e_5]` (K the stiffness W z_g - B z_b; the quadratic, lift, drag and
    /// Coriolis terms have zero slope at rest), against central finite differences of
    /// [`SixDof::derivatives`], every entry to 1e-6 of the largest.
    #[test]
    fn rest_linearisation_matches_finite_differences() {
        let p = SixDofParams::remus100_fossen();
        let plant = SixDof::new(&p);
        let (a, coords) = rest_linearisation(&p);
        let eps = 1e-6;
        let scale = a.iter().flatten().fold(0.0f64, |m, &x| m.max(x.abs()));
        for (c, &coord) in coords.iter().enumerate() {
            let mut hi = [0.0; STATE_N];
            let mut lo = [0.0; STATE_N];
            hi[coord] = eps;
            lo[coord] = -eps;
            let fh = plant.derivatives(&hi, &[0.0; 3], &[0.0; 3]);
            let fl = plant.derivatives(&lo, &[0.0; 3], &[0.0; 3]);
            for i in 0..6 {
                let fd = (fh[NU + i] - fl[NU + i]) / (2.0 * eps);
                assert!(
                    (fd - a[i][c]).abs() <= 1e-6 * scale,
                    "d nu_dot[{i}] / d {}: fd {fd}, analytic {}",
                    STATE_NAMES[coord],
                    a[i][c]
                );
            }
        }
    }

    /// `d nu_dot / d (u, v, w, p, q, r, phi, theta)` at rest, analytic, and the state indices.
    fn rest_linearisation(p: &SixDofParams) -> ([[f64; 8]; 6], [usize; 8]) {
        let m = p.mass_matrix();
        let inv = nalgebra::Matrix6::from_fn(|i, j| m[i][j])
            .try_inverse()
            .unwrap();
        let k = p.roll_stiffness();
        let mut a = [[0.0; 8]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            for j in 0..6 {
                row[j] = -inv[(i, j)] * p.damping_linear[j];
            }
            row[6] = -inv[(i, 3)] * k;
            row[7] = -inv[(i, 4)] * (p.weight() * p.r_g[2] - p.buoyancy * p.r_b[2]);
        }
        (a, [NU, NU + 1, NU + 2, NU + 3, NU + 4, NU + 5, 3, 4])
    }

    /// Roll as a damped oscillator about the restoring moment. A free roll decay from 0.02 rad
    /// at rest (no propeller, no fins) is measured from its peaks (damped period, logarithmic
    /// decrement) and compared with (a) the textbook oscillator from the parameters,
    /// `omega_n = sqrt(K / M44')`, `zeta = D44 / (2 sqrt(K M44'))`, where `M44' = M44 -
    /// M24 M42 / M22` is the roll inertia with the sway it drags along (the CG below the CO
    /// couples them; the sway damping, 20 s, is slow against the 1 s roll period), to 0.5%; and
    /// (b) the exact eigenvalues of the linearisation (checked by finite differences above) of
    /// the (v, p, phi) subsystem, to 1e-3.
    #[test]
    fn roll_decays_as_the_damped_oscillator_of_its_parameters() {
        let p = SixDofParams::remus100_fossen();
        let plant = SixDof::new(&p);
        let h = 0.001;
        let mut x = [0.0; STATE_N];
        x[3] = 0.02;
        let mut phi = vec![x[3]];
        for _ in 0..4000 {
            x = plant.rk4_step(&x, &[0.0; 3], &[0.0; 3], h);
            phi.push(x[3]);
        }
        // Peaks refined by the parabola through the three samples around each.
        let mut peaks = Vec::new();
        for k in 1..phi.len() - 1 {
            if phi[k] > phi[k - 1] && phi[k] >= phi[k + 1] && phi[k] > 0.0 {
                let (a, b, c) = (phi[k - 1], phi[k], phi[k + 1]);
                let d = 0.5 * (a - c) / (a - 2.0 * b + c);
                peaks.push(((k as f64 + d) * h, b - 0.25 * (a - c) * d));
            }
        }
        assert!(peaks.len() >= 3, "{peaks:?}");
        let t_d = peaks[2].0 - peaks[1].0;
        let delta = (peaks[1].1 / peaks[2].1).ln();
        let zeta_sim = delta / (4.0 * PI * PI + delta * delta).sqrt();
        let omega_sim = 2.0 * PI / (t_d * (1.0 - zeta_sim * zeta_sim).sqrt());
        // (a) The textbook oscillator.
        let m = p.mass_matrix();
        let k = p.roll_stiffness();
        let m44 = m[3][3] - m[1][3] * m[3][1] / m[1][1];
        let omega = (k / m44).sqrt();
        let zeta = p.damping_linear[3] / (2.0 * (k * m44).sqrt());
        eprintln!(
            "roll: simulated omega_n {omega_sim:.5} rad/s zeta {zeta_sim:.5}; oscillator              {omega:.5}, {zeta:.5}"
        );
        assert!(
            (omega_sim / omega - 1.0).abs() < 5e-3,
            "{omega_sim} vs {omega}"
        );
        assert!((zeta_sim / zeta - 1.0).abs() < 5e-3, "{zeta_sim} vs {zeta}");
        // (b) The (v, p, phi) block of the linearisation: states v (1), p (3), phi (6).
        let (a, _) = rest_linearisation(&p);
        let sub = nalgebra::Matrix3::new(
            a[1][1], a[1][3], a[1][6], a[3][1], a[3][3], a[3][6], 0.0, 1.0, 0.0,
        );
        let ev = sub.complex_eigenvalues();
        let osc = ev.iter().find(|e| e.im > 0.0).expect("an oscillatory pair");
        let omega_lin = osc.norm();
        let zeta_lin = -osc.re / omega_lin;
        eprintln!("roll: linearisation omega_n {omega_lin:.5} zeta {zeta_lin:.5}");
        assert!((omega_sim / omega_lin - 1.0).abs() < 1e-3);
        assert!((zeta_sim / zeta_lin - 1.0).abs() < 1e-3);
    }

    /// The anchor's parameters with damping, drag, lift, fins, propeller and restoring off (CB at
    /// the CG, B = W), a full symmetric added mass: `C_RB` and `C_A` (the anchor's zeroed
    /// pattern and the full one) are skew-symmetric, so `nu^T C(nu) nu = 0` (to 1e-12 of
    /// `|nu|^2 |M|`) and the kinetic energy `nu^T M nu / 2` stays constant: over 10 s of RK4 at
    /// 2 ms, to 1e-9 relative (RK4's energy error at this step, measured 1e-11).
    #[test]
    fn kinetic_energy_is_conserved_without_damping_and_restoring() {
        for full_ca in [false, true] {
            let mut p = SixDofParams::remus100_fossen();
            p.damping_linear = [0.0; 6];
            p.damping_fade = [0.0; 6];
            p.crossflow.cd = 0.0;
            p.hull.area = 0.0;
            p.rudder.area = 0.0;
            p.stern_plane.area = 0.0;
            p.r_b = p.r_g;
            p.buoyancy = p.weight();
            p.roll_unstable_ok = true; // neutral: no restoring at all
            for (i, j, v) in [(1, 5, 0.6), (2, 4, -0.5), (0, 3, 0.05), (3, 5, 0.01)] {
                p.added_mass[i][j] = v;
                p.added_mass[j][i] = v;
            }
            if full_ca {
                p.coriolis_added = [[1.0; 6]; 6];
            }
            p.check().unwrap();
            let plant = SixDof::new(&p);
            let m = p.mass_matrix();
            let m_scale = m.iter().flatten().fold(0.0f64, |a, &x| a.max(x.abs()));
            for s in 0..100 {
                let nu: [f64; 6] = std::array::from_fn(|i| ((s * 6 + i) as f64 * 1.7).sin());
                let mut x = [0.0; STATE_N];
                x[NU..NU + 6].copy_from_slice(&nu);
                let c = plant.forces(&x, &nu, &[0.0; 3]).coriolis;
                let power: f64 = (0..6).map(|i| c[i] * nu[i]).sum();
                let n2: f64 = nu.iter().map(|v| v * v).sum();
                assert!(power.abs() <= 1e-12 * n2 * m_scale, "{power}");
            }
            let mut x = [0.0; STATE_N];
            x[NU..NU + 6].copy_from_slice(&[1.0, 0.2, -0.1, 0.5, 0.3, -0.4]);
            let energy =
                |x: &[f64; STATE_N]| plant.kinetic_energy(&std::array::from_fn(|i| x[NU + i]));
            let e0 = energy(&x);
            let mut drift = 0.0f64;
            for _ in 0..5000 {
                x = plant.rk4_step(&x, &[0.0; 3], &[0.0; 3], 0.002);
                drift = drift.max((energy(&x) / e0 - 1.0).abs());
            }
            eprintln!("energy drift (full C_A: {full_ca}): {drift:.2e}");
            assert!(drift < 1e-9, "{drift}");
        }
    }

    /// Runs `steps` RK4 steps of `h` with lane `i` of the initial state, commands and current
    /// set by [`lane_inputs`].
    fn run_lanes<L: Num>(plant: &SixDof<L>, steps: usize, h: f64) -> [L; STATE_N] {
        let ins: Vec<_> = (0..L::LANES).map(lane_inputs).collect();
        let mut x: [L; STATE_N] =
            std::array::from_fn(|j| from_fn(|i| <L::Scalar as Real>::from_f64(ins[i].0[j])));
        let cmd: [L; 3] =
            std::array::from_fn(|j| from_fn(|i| <L::Scalar as Real>::from_f64(ins[i].1[j])));
        let vc: [L; 3] =
            std::array::from_fn(|j| from_fn(|i| <L::Scalar as Real>::from_f64(ins[i].2[j])));
        for _ in 0..steps {
            x = plant.rk4_step(&x, &cmd, &vc, L::c(h));
        }
        x
    }

    /// Lane `i`'s initial state, commands and current: different in every lane.
    fn lane_inputs(i: usize) -> ([f64; STATE_N], [f64; 3], [f64; 3]) {
        let f = i as f64;
        let mut x = [0.0; STATE_N];
        x[3] = 0.01 * (f - 3.0);
        x[4] = -0.02 * f;
        x[NU] = 0.3 + 0.15 * f;
        x[NU + 1] = 0.02 * (f - 5.0);
        x[NU + 5] = 0.01 * f;
        x[N_RPM] = 100.0 * f;
        let cmd = [(f - 7.0) * 1.5 * D2R, (4.0 - f) * D2R, 600.0 + 60.0 * f];
        let vc = [0.1 * (f % 3.0), -0.05 * (f % 4.0), 0.0];
        (x, cmd, vc)
    }

    /// f64 and f32 scalars and SIMD packs agree lane by lane: each pack lane gives the bits of
    /// the scalar run of its inputs (5 s of RK4 at 10 ms, different inputs in every lane), and
    /// f32 follows f64 to 1e-3 of each state's scale (what the GPU mirror will have to meet).
    #[test]
    fn packs_equal_scalars_and_f32_follows_f64() {
        let p = SixDofParams::remus100_fossen();
        let (steps, h) = (500, 0.01);
        let pack64 = run_lanes(&SixDof::<PackF64>::new(&p), steps, h);
        let pack32 = run_lanes(&SixDof::<PackF32>::new(&p), steps, h);
        let p64 = SixDof::<f64>::new(&p);
        let p32 = SixDof::<f32>::new(&p);
        let scale = [
            10.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1000.0, 1.0, 1.0,
        ];
        let mut worst = 0.0f64;
        for i in 0..<PackF32 as Num>::LANES {
            let (x0, cmd, vc) = lane_inputs(i);
            let mut s64 = x0;
            let mut s32: [f32; STATE_N] = x0.map(|v| v as f32);
            let (c32, v32) = (cmd.map(|v| v as f32), vc.map(|v| v as f32));
            for _ in 0..steps {
                s64 = p64.rk4_step(&s64, &cmd, &vc, h);
                s32 = p32.rk4_step(&s32, &c32, &v32, h as f32);
            }
            for j in 0..STATE_N {
                if i < <PackF64 as Num>::LANES {
                    assert_eq!(
                        pack64[j].lane(i).to_bits(),
                        s64[j].to_bits(),
                        "lane {i} {j}"
                    );
                }
                assert_eq!(
                    pack32[j].lane(i).to_bits(),
                    s32[j].to_bits(),
                    "lane {i} {j}"
                );
                worst = worst.max((s32[j] as f64 - s64[j]).abs() / scale[j]);
            }
        }
        eprintln!("f32 vs f64 after 5 s: {worst:.2e} of the state scale");
        assert!(worst < 1e-3, "{worst}");
    }

    /// The anchor's "31.9 kg" (remus100.py's docstring) is the mass plus the surge added mass:
    /// the spheroid's mass is 31.03 kg, and `mass + M_A[0][0]` is 31.87 kg.
    #[test]
    fn the_anchors_31_9_kg_is_mass_plus_surge_added_mass() {
        let p = SixDofParams::remus100_fossen();
        assert!((p.mass - 31.03).abs() < 0.01, "{}", p.mass);
        assert!((p.mass + p.added_mass[0][0] - 31.87).abs() < 0.005);
    }

    /// Bad input is an error with a hint, not a panic: a mass matrix that is not symmetric or
    /// not positive definite, a CG at or above the CB (unless meant), fin limits beyond stall,
    /// an asymmetric C_A pattern, a non-finite value.
    #[test]
    fn bad_parameters_are_refused_with_a_hint() {
        let good = SixDofParams::remus100_fossen();
        assert_eq!(good.check(), Ok(()));
        let refused = |edit: &dyn Fn(&mut SixDofParams), want: &str| {
            let mut p = good;
            edit(&mut p);
            let err = p.check().expect_err(want);
            assert!(err.contains(want) && err.contains("hint"), "{err}");
        };
        refused(&|p| p.added_mass[1][5] = 0.3, "not symmetric");
        refused(&|p| p.added_mass[0][0] = -40.0, "not positive definite");
        refused(
            &|p| {
                p.added_mass[1][5] = 40.0;
                p.added_mass[5][1] = 40.0;
            },
            "not positive definite",
        );
        refused(&|p| p.r_g[2] = -0.01, "no roll stability");
        refused(&|p| p.r_g[2] = 0.0, "no roll stability");
        let mut meant = good;
        meant.r_g[2] = -0.01;
        meant.roll_unstable_ok = true;
        assert_eq!(meant.check(), Ok(()));
        refused(
            &|p| p.rudder.actuator.limit = 30.0 * D2R,
            "rudder limit 30.00 deg is beyond",
        );
        refused(&|p| p.stern_plane.stall = 10.0 * D2R, "stern_plane limit");
        refused(&|p| p.coriolis_added[3][5] = 0.0, "coriolis_added[5][3]");
        refused(&|p| p.hull.cd0 = f64::NAN, "not finite");
        refused(&|p| p.propeller.actuator.time_constant = 0.0, "propeller");
    }

    /// The actuator model: a command beyond the limit drives the state to the limit, along the
    /// rate limit while `(x_c - x) / T` exceeds it and the first-order lag after. Propeller with
    /// a 100 rpm/s rate limit and `T = 1 s`, commanded 3000 rpm (limit 1525) from 0:
    /// `n = 100 t` until `n = 1425` (t = 14.25 s), then `n = 1525 - 100 exp(-(t - 14.25))`;
    /// rudder commanded 30 deg (limit 15 deg, no rate limit, `T = 0.1 s`):
    /// `delta = 15 deg (1 - exp(-t / 0.1))`. RK4 at 1 ms, to 1e-6 of the range.
    #[test]
    fn actuators_follow_their_lag_rate_and_limit() {
        let mut p = SixDofParams::remus100_fossen();
        p.propeller.actuator.rate = 100.0;
        let plant = SixDof::new(&p);
        let lim = p.rudder.actuator.limit;
        let mut x = [0.0; STATE_N];
        let h = 0.001;
        for k in 1..=20_000 {
            x = plant.rk4_step(&x, &[2.0 * lim, 0.0, 3000.0], &[0.0; 3], h);
            let t = k as f64 * h;
            let n = if t <= 14.25 {
                100.0 * t
            } else {
                1525.0 - 100.0 * (-(t - 14.25)).exp()
            };
            assert!(
                (x[N_RPM] - n).abs() < 1525.0 * 1e-6,
                "t {t}: {} vs {n}",
                x[N_RPM]
            );
            let d = lim * (1.0 - (-t / 0.1).exp());
            assert!(
                (x[DELTA_R] - d).abs() < lim * 1e-6,
                "t {t}: {} vs {d}",
                x[DELTA_R]
            );
        }
    }

    /// The Coriolis products by cross products, less the entries the gains take out, are the
    /// matrix form `sum_j g_ij C_ij(nu) nu_j` (to rounding), for the anchor's gain pattern, the
    /// textbook one and a fractional one.
    #[test]
    fn coriolis_by_cross_products_is_the_matrix_form() {
        let mut rng = 0x9e3779b97f4a7c15u64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let anchor = SixDofParams::remus100_fossen();
        let mut full = anchor;
        full.coriolis_added = [[1.0; 6]; 6];
        full.coriolis_rb = 0.7;
        let mut frac = anchor;
        frac.coriolis_added[3][5] = 0.25;
        frac.coriolis_added[5][3] = 0.25;
        for p in [anchor, full, frac] {
            let plant = SixDof::<f64>::new(&p);
            for _ in 0..200 {
                let nu: [f64; 6] = std::array::from_fn(|_| 2.0 * next());
                let x = [0.0; STATE_N];
                let f = plant.forces(&x, &nu, &[0.0; 3]).coriolis;
                let rb = coriolis_times(&plant.m_rb, &[[p.coriolis_rb; 6]; 6], &nu);
                let ca = coriolis_times(&plant.m_a, &p.coriolis_added, &nu);
                for i in 0..6 {
                    let want = -(rb[i] + ca[i]);
                    assert!(
                        (f[i] - want).abs() <= 1e-12 * (1.0 + want.abs()),
                        "{i}: {} {want}",
                        f[i]
                    );
                }
            }
        }
    }
}
