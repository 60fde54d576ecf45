//! The baseline practitioners fly (docs/model.md#15-the-los-pid-baseline): guidance towards the
//! moving target point with a look-ahead distance (Breivik and Fossen's constant-bearing law, the
//! 3-D form of LOS pursuit of a moving point), feeding PID autopilots of surge speed (`tau_u`),
//! pitch (`tau_q`) and heading (`tau_r`) with the derivative on the measured rate and
//! back-calculation anti-windup against the actuators' limits.
//!
//! Guidance (pure pursuit of the moving target point): with `p` the vehicle's position and
//! `p_t`, `v_t` the target's position and velocity (earth frame, z down), `d = p_t - p`,
//! `rho = |d|` and `e = d / rho` the line of sight, the desired heading and pitch point the nose
//! along the line of sight (`psi_d = atan2(d_y, d_x)`, `theta_d = atan2(-d_z, |d_xy|)` limited to
//! `max_pitch_rad`), and the desired surge speed closes the distance:
//! `u_d = v_t . e + U_a rho / sqrt(rho^2 + Delta^2)` (`U_a`: approach speed, `Delta`: look-ahead
//! distance; far away the vehicle closes at `U_a` faster than the target recedes, within
//! `Delta` the approach term fades linearly, `rho' = -(U_a / Delta) rho`). The nose on the target
//! is `theta_e = psi_e = 0` of the `mirrored` convention (docs/model.md#3); under the `paper`
//! convention (target dead astern at zero error) its `psi_e` stays near pi.
//!
//! Autopilots, per loop `j` with error `e_j`, measured rate `y'_j` and integral state `I_j`
//! (force or moment units): `tau_j = kp_j e_j + I_j - kd_j y'_j`,
//! `I'_j = ki_j e_j + (sat_j(tau_j) - tau_j) / tt_j` (the second term only with actuators in the
//! study: it pulls the integral back while the command is beyond the limit, so it stays bounded).
//! Surge is PI (`kd_u = 0`: no acceleration is measured). The integrals live in the state's
//! `lambda` slots (`state::LAMBDA + j`), so the sampled loop advances them by forward Euler like
//! the adaptive estimates.
//!
//! Default gains: pole placement on each linearised channel of the nominal model
//! ([`LosPid::design`]).
//!
//! The GPU twin is `shaders/los_pid.wgsl`, in a module of its own (`shader::source_for`).

use crate::model::Vehicle;
use crate::{Num, Real};

/// One PID loop. Units: `kp` [N per unit of error], `ki` [N per unit of error and second], `kd`
/// [N per unit of rate] (N m for the moments), `tt_s` [s].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pid<T = f64> {
    pub kp: T,
    pub ki: T,
    pub kd: T,
    /// Anti-windup tracking time `T_t` [s] of the back-calculation.
    pub tt_s: T,
}

impl<T: Real> Pid<T> {
    pub fn cast<U: Real>(&self) -> Pid<U> {
        let c = |x: T| U::c(x.to_f64());
        Pid {
            kp: c(self.kp),
            ki: c(self.ki),
            kd: c(self.kd),
            tt_s: c(self.tt_s),
        }
    }
}

/// The LOS + PID controller's parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LosPid<T = f64> {
    /// `Delta` [m]: the look-ahead distance over which the approach term fades.
    pub lookahead_m: T,
    /// `U_a` [m/s]: the approach speed relative to the target when far from it.
    pub approach_speed_mps: T,
    /// The limit of the desired pitch [rad].
    pub max_pitch_rad: T,
    /// The loops of surge speed, pitch and heading (the input order `tau_u, tau_q, tau_r`).
    pub loops: [Pid<T>; 3],
}

/// The design of the default gains: closed-loop bandwidth `omega` [rad/s] of each linearised loop
/// (surge, pitch, heading) and the guidance's defaults (docs/model.md#15-the-los-pid-baseline).
pub const DESIGN_OMEGA_RADPS: [f64; 3] = [1.0, 1.0, 1.0];
/// Default look-ahead distance [m].
pub const DEFAULT_LOOKAHEAD_M: f64 = 5.0;
/// Default approach speed [m/s].
pub const DEFAULT_APPROACH_SPEED_MPS: f64 = 1.5;
/// Default limit of the desired pitch [rad] (30 deg).
pub const DEFAULT_MAX_PITCH_RAD: f64 = std::f64::consts::FRAC_PI_6;

impl LosPid<f64> {
    /// The default gains for nominal model `m` by pole placement on the linearised channels:
    ///
    /// - surge `m11 u' = -d11 u + tau_u` with PI: `m11 s^2 + (d11 + kp) s + ki`, a double pole at
    ///   `-omega_u`: `kp = 2 omega m11 - d11`, `ki = omega^2 m11`;
    /// - pitch `m55 theta'' = -d55 theta' - k theta + tau_q` (`k = rho g nabla GM_L`) with PID:
    ///   `m55 s^3 + (d55 + kd) s^2 + (k + kp) s + ki`, a triple pole at `-omega`:
    ///   `kd = 3 omega m55 - d55`, `kp = 3 omega^2 m55 - k`, `ki = omega^3 m55`;
    /// - heading `m66 psi'' = -d66 psi' + tau_r` likewise with `k = 0`.
    ///
    /// A gain that would come out negative (a plant already faster than the design) is 0. The
    /// anti-windup tracking time is `tt = 1/omega`, between the design's derivative time
    /// `Td = kd/kp` (about `1/omega`) and integral time `Ti = kp/ki` (about `3/omega`).
    pub fn design(m: &Vehicle<f64>, omega: [f64; 3]) -> Self {
        let [wu, wq, wr] = omega;
        let surge = Pid {
            kp: (2.0 * wu * m.m11 - m.d11).max(0.0),
            ki: wu * wu * m.m11,
            kd: 0.0,
            tt_s: 1.0 / wu,
        };
        let third = |w: f64, mass: f64, damp: f64, spring: f64| Pid {
            kp: (3.0 * w * w * mass - spring).max(0.0),
            ki: w * w * w * mass,
            kd: (3.0 * w * mass - damp).max(0.0),
            tt_s: 1.0 / w,
        };
        LosPid {
            lookahead_m: DEFAULT_LOOKAHEAD_M,
            approach_speed_mps: DEFAULT_APPROACH_SPEED_MPS,
            max_pitch_rad: DEFAULT_MAX_PITCH_RAD,
            loops: [
                surge,
                third(wq, m.m55, m.d55, m.rho_g_gml),
                third(wr, m.m66, m.d66, 0.0),
            ],
        }
    }
}

impl<T: Real> LosPid<T> {
    pub fn cast<U: Real>(&self) -> LosPid<U> {
        LosPid {
            lookahead_m: U::c(self.lookahead_m.to_f64()),
            approach_speed_mps: U::c(self.approach_speed_mps.to_f64()),
            max_pitch_rad: U::c(self.max_pitch_rad.to_f64()),
            loops: self.loops.map(|l| l.cast()),
        }
    }
}

/// The guidance's set points `(u_d [m/s], theta_d [rad], psi_d [rad])` at position `p` for the
/// target at `pd` moving with `pd_dot` (earth frame, z down).
#[inline(always)]
pub fn guidance<T: Num>(g: &LosPid<T::Scalar>, p: &[T; 3], pd: &[T; 3], pd_dot: &[T; 3]) -> [T; 3] {
    let d = [pd[0] - p[0], pd[1] - p[1], pd[2] - p[2]];
    let h2 = d[0] * d[0] + d[1] * d[1];
    let rho2 = h2 + d[2] * d[2];
    let rho = rho2.sqrt();
    let delta = T::splat(g.lookahead_m);
    // `v_t . e` (0 on the target itself, where the line of sight is undefined).
    let closing = pd_dot[0] * d[0] + pd_dot[1] * d[1] + pd_dot[2] * d[2];
    let along = T::select(rho.gt(T::zero()), closing / rho, T::zero());
    let u_d = along + T::splat(g.approach_speed_mps) * rho / (rho2 + delta * delta).sqrt();
    let lim = T::splat(g.max_pitch_rad);
    let theta = (-d[2]).atan2(h2.sqrt());
    let theta_d = T::select(theta.gt(lim), lim, T::select(theta.lt(-lim), -lim, theta));
    [u_d, theta_d, d[1].atan2(d[0])]
}

/// `x` wrapped to `[-pi, pi]`.
#[inline(always)]
pub fn wrap_angle<T: Num>(x: T) -> T {
    let (s, c) = x.sin_cos();
    s.atan2(c)
}

/// One loop's command `tau = kp e + integral - kd rate` and the integral's derivative for the
/// command's saturated value `sat` (pass `tau` itself without actuators).
#[inline(always)]
pub fn pid_command<T: Num>(l: &Pid<T::Scalar>, e: T, rate: T, integral: T) -> T {
    T::splat(l.kp) * e + integral - T::splat(l.kd) * rate
}

/// The integral's derivative `ki e + (sat - tau) / tt`.
#[inline(always)]
pub fn pid_integral_rate<T: Num>(l: &Pid<T::Scalar>, e: T, tau: T, sat: T) -> T {
    let aw = sat - tau;
    T::splat(l.ki) * e + aw / T::splat(l.tt_s)
}

/// The loops' errors `(u_d - u, theta_d - theta, wrap(psi_d - psi))` at pose `eta` and velocities
/// `nu` for set points `sp` (from [`guidance`]).
#[inline(always)]
pub fn loop_errors<T: Num>(sp: &[T; 3], eta: &[T; 5], nu: &[T; 5]) -> [T; 3] {
    [sp[0] - nu[0], sp[1] - eta[3], wrap_angle(sp[2] - eta[4])]
}

/// The measured rates of the loops with derivative action `(0, q, r)` (surge has none).
#[inline(always)]
pub fn loop_rates<T: Num>(nu: &[T; 5]) -> [T; 3] {
    [T::zero(), nu[3], nu[4]]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Disturbance, Sine, Vehicle};
    use crate::scenario::paper_setup;
    use crate::sea::SeaParams;
    use crate::sim::{dynamics, dynamics_at, state, Setup, State, TimeTerms};

    /// The paper's setup with `los_pid` and a target far ahead on +x, moving at 1 m/s along x
    /// (the set points barely change with the vehicle's position: the channels decouple).
    fn straight_setup() -> Setup<f64> {
        let mut s = paper_setup("los_pid");
        for a in s.reference.axes.iter_mut() {
            a.offset = 0.0;
            a.slope = 0.0;
            a.sines = [Sine::default(); crate::model::MAX_SINES];
        }
        s.reference.axes[0].offset = 1e5;
        s.reference.axes[0].slope = 1.0;
        s
    }

    fn law(s: &Setup<f64>) -> LosPid<f64> {
        match s.controller.law {
            crate::control::Law::LosPid(g) => g,
            _ => panic!("los_pid"),
        }
    }

    /// `det(sI - A)` of a 3x3 `A` as `(c2, c1, c0)` of `s^3 + c2 s^2 + c1 s + c0`.
    fn char_poly3(a: [[f64; 3]; 3]) -> [f64; 3] {
        let tr = a[0][0] + a[1][1] + a[2][2];
        let minors = a[0][0] * a[1][1] - a[0][1] * a[1][0] + a[0][0] * a[2][2] - a[0][2] * a[2][0]
            + a[1][1] * a[2][2]
            - a[1][2] * a[2][1];
        let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
        [-tr, minors, -det]
    }

    /// The Jacobian of the implemented closed loop (`sim::dynamics`) over the state indices `ix`
    /// at `x0`, by central differences.
    fn jacobian<const N: usize>(s: &Setup<f64>, x0: &State<f64>, ix: [usize; N]) -> [[f64; N]; N] {
        let v = Vehicle::PAPER;
        let dist = Disturbance::none();
        let mut jac = [[0.0; N]; N];
        for (c, &col) in ix.iter().enumerate() {
            let h = 1e-6;
            let (mut xp, mut xm) = (*x0, *x0);
            xp[col] += h;
            xm[col] -= h;
            let fp = dynamics(s, &v, &dist, &[0.0; 5], 0.0, &xp).dx;
            let fm = dynamics(s, &v, &dist, &[0.0; 5], 0.0, &xm).dx;
            for (r, &row) in ix.iter().enumerate() {
                jac[r][c] = (fp[row] - fm[row]) / (2.0 * h);
            }
        }
        jac
    }

    #[test]
    fn linearised_loops_have_the_designed_poles() {
        // The preset's design (omega = 1 rad/s) and another one, where `omega` and `1/omega` and
        // the powers of omega differ.
        for omega in [DESIGN_OMEGA_RADPS, [1.5, 2.0, 1.25]] {
            let mut s = straight_setup();
            let m = Vehicle::PAPER;
            if omega != DESIGN_OMEGA_RADPS {
                s.controller.law = crate::control::Law::LosPid(LosPid::design(&m, omega));
            }
            let g = law(&s);
            // The anti-windup tracking time of the documentation, 1/omega.
            for j in 0..3 {
                assert_eq!(g.loops[j].tt_s, 1.0 / omega[j], "loop {j} of {omega:?}");
            }
            designed_poles(&s, &g, omega);
        }
        // The design reaches the plant's own damping: a slower design for the heading loop of a
        // vehicle with more damping than 3 omega m66 clips kd at 0 (no negative gain).
        let m = Vehicle::PAPER;
        let slow = LosPid::design(&m, [1.0, 1.0, 0.1]);
        assert_eq!(slow.loops[2].kd, 0.0);
        assert!(slow
            .loops
            .iter()
            .all(|l| l.kp >= 0.0 && l.ki > 0.0 && l.kd >= 0.0));
    }

    /// The closed loop `s` (law `g`, designed for `omega`) linearised on the design's operating
    /// point has the poles of the design.
    fn designed_poles(s: &Setup<f64>, g: &LosPid<f64>, omega: [f64; 3]) {
        let m = Vehicle::PAPER;
        // On the design's operating point: on course, level, at the set speed.
        let mut x0 = State::<f64>::from_element(0.0);
        let u_d = guidance::<f64>(g, &[0.0; 3], &[1e5, 0.0, 0.0], &[1.0, 0.0, 0.0])[0];
        x0[state::NU] = u_d;
        x0[state::LAMBDA] = m.d11 * u_d;
        let [wu, wq, wr] = omega;
        // Surge: (u, I_u), a double pole at -omega_u: s^2 + 2 w s + w^2.
        let j = jacobian(s, &x0, [state::NU, state::LAMBDA]);
        let (tr, det) = (j[0][0] + j[1][1], j[0][0] * j[1][1] - j[0][1] * j[1][0]);
        assert!((-tr - 2.0 * wu).abs() < 1e-6, "surge trace {tr}");
        assert!((det - wu * wu).abs() < 1e-6, "surge det {det}");
        // Pitch (theta, q, I_q) and heading (psi, r, I_r): a triple pole at -omega,
        // (s + w)^3 = s^3 + 3 w s^2 + 3 w^2 s + w^3.
        for (w, ix) in [
            (wq, [state::ETA + 3, state::NU + 3, state::LAMBDA + 1]),
            (wr, [state::ETA + 4, state::NU + 4, state::LAMBDA + 2]),
        ] {
            let c = char_poly3(jacobian(s, &x0, ix));
            let want = [3.0 * w, 3.0 * w * w, w * w * w];
            for k in 0..3 {
                assert!((c[k] - want[k]).abs() < 1e-6, "{ix:?}: {c:?} vs {want:?}");
            }
        }
    }

    /// The integral of the heading loop under a heading error the yaw moment cannot correct:
    /// with back-calculation it settles at `sat - kp e + ki tt e` (bounded); without (an
    /// anti-windup time of 10^12 s) it grows as `ki e t`.
    #[test]
    fn anti_windup_keeps_the_integral_bounded_under_saturation() {
        let mut s = straight_setup();
        s.sea.actuators = true;
        // The target abeam (psi_d = pi/2), the vehicle held at psi = 0: e = pi/2.
        s.reference.axes[0].offset = 0.0;
        s.reference.axes[0].slope = 0.0;
        s.reference.axes[1].offset = 1e5;
        let sea = SeaParams {
            r_min: -5.0,
            r_max: 5.0,
            ..SeaParams::default()
        };
        let run = |s: &Setup<f64>| -> Vec<f64> {
            let tt = TimeTerms::at(s, &Disturbance::none(), 0.0);
            let mut x = State::<f64>::from_element(0.0);
            let mut path = Vec::new();
            let h = 0.01;
            for _ in 0..20_000 {
                let ev = dynamics_at(
                    s,
                    &Vehicle::PAPER,
                    None,
                    &sea,
                    &[0.0; crate::law::MAX_LAW_DRAWS],
                    &tt,
                    &[0.0; 5],
                    &[0.0; 3],
                    &x,
                );
                assert_eq!(ev.tau[2], ev.tau_cmd[2].clamp(-5.0, 5.0));
                x[state::LAMBDA + 2] += h * ev.dx[state::LAMBDA + 2];
                path.push(x[state::LAMBDA + 2]);
            }
            path
        };
        let g = law(&s).loops[2];
        let e = std::f64::consts::FRAC_PI_2;
        let bound = 5.0 - g.kp * e + g.ki * g.tt_s * e;
        let with = run(&s);
        // From 0 straight to the bound, never beyond it.
        let (lo, hi) = (bound.min(0.0) - 1e-9, bound.max(0.0) + 1e-9);
        assert!(with.iter().all(|&i| lo <= i && i <= hi), "{lo} .. {hi}");
        assert!(
            (with.last().unwrap() - bound).abs() < 1e-6,
            "{}",
            with.last().unwrap()
        );
        let mut off = s;
        if let crate::control::Law::LosPid(l) = &mut off.controller.law {
            l.loops[2].tt_s = 1e12;
        }
        let without = run(&off);
        assert!(
            without.last().unwrap().abs() > 50.0 * bound.abs(),
            "{}",
            without.last().unwrap()
        );
    }

    #[test]
    fn guidance_points_at_the_target_and_closes_at_the_approach_speed() {
        let g = LosPid::design(&Vehicle::PAPER, DESIGN_OMEGA_RADPS);
        // Target 100 m ahead-left and 10 m up, at rest: the nose along the line of sight.
        let sp = guidance::<f64>(&g, &[0.0; 3], &[60.0, 80.0, -10.0], &[0.0; 3]);
        assert!((sp[2] - 80f64.atan2(60.0)).abs() < 1e-15);
        assert!((sp[1] - 10f64.atan2(100.0)).abs() < 1e-15);
        let rho = 10_100f64.sqrt();
        let want = g.approach_speed_mps * rho / (rho * rho + g.lookahead_m.powi(2)).sqrt();
        assert!((sp[0] - want).abs() < 1e-12);
        // A moving target: its velocity's component along the line of sight is added,
        // `v_t . d / rho` (d = (60, 80, -10), v_t = (0.3, -0.2, 0.1): (18 - 16 - 1) / rho).
        let moving = guidance::<f64>(&g, &[0.0; 3], &[60.0, 80.0, -10.0], &[0.3, -0.2, 0.1]);
        assert!((moving[0] - (1.0 / rho + want)).abs() < 1e-12, "{moving:?}");
        assert_eq!((moving[1], moving[2]), (sp[1], sp[2]));
        // Below the target's depth by more than the limit allows: the lower pitch limit.
        let sp_down = guidance::<f64>(&g, &[0.0; 3], &[1.0, 0.0, 50.0], &[0.0; 3]);
        assert_eq!(sp_down[1], -g.max_pitch_rad);
        // On the target: its speed along nothing, no approach, level, heading 0.
        let sp = guidance::<f64>(&g, &[1.0, 2.0, 3.0], &[1.0, 2.0, 3.0], &[1.0, 0.0, 0.0]);
        assert_eq!(sp, [0.0, 0.0, 0.0]);
        // Straight above: the pitch limit.
        let sp = guidance::<f64>(&g, &[0.0; 3], &[0.0, 0.0, -50.0], &[0.0; 3]);
        assert_eq!(sp[1], g.max_pitch_rad);
        assert!(
            (wrap_angle(3.0 * std::f64::consts::PI / 2.0) + std::f64::consts::FRAC_PI_2).abs()
                < 1e-15
        );
    }
}
