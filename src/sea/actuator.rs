//! The actuators between the controller's command and the plant (docs/model.md#14-the-loop-at-sea):
//! saturation (with an optional fin-like limit that falls with surge speed squared), a rate limit
//! and a first-order lag, in that order.
//!
//! What is saturated, rate-limited and lagged is the actuator's deflection, written as the input
//! it gives at full authority ([`deflection`]: the command over the [`authority`] at the speed it
//! is received at); the input delivered is the authority at the current speed times it
//! ([`moment`]). So a fin never delivers more than its limits at the speed it moves at, however
//! fast the vehicle slows. With constant limits (no `fin_speed_mps`) the authority is exactly 1
//! and the deflection is the input itself.
//!
//! The rate limit acts per control sample (the command is held between samples, so a rate limit
//! in continuous time would only shape the jump at each sample). The lag
//! `T y' = y_target - y` has the sample's (held) target as its input, so it is solved exactly:
//! `y(t0 + h) = y_target + (y(t0) - y_target) exp(-h/T)`, with no dependence on the plant step.

use super::SeaParams;
use crate::Num;

/// `(min, max, rate_per_s, lag_s, fin_speed_mps, fin_floor)` of input `j` (`tau_u`, `tau_q`,
/// `tau_r`).
#[inline(always)]
pub fn input<T: Copy>(p: &SeaParams<T>, j: usize) -> [T; 6] {
    match j {
        0 => [
            p.u_min,
            p.u_max,
            p.u_rate,
            p.u_lag_s,
            p.u_fin_speed_mps,
            p.u_fin_floor,
        ],
        1 => [
            p.q_min,
            p.q_max,
            p.q_rate,
            p.q_lag_s,
            p.q_fin_speed_mps,
            p.q_fin_floor,
        ],
        _ => [
            p.r_min,
            p.r_max,
            p.r_rate,
            p.r_lag_s,
            p.r_fin_speed_mps,
            p.r_fin_floor,
        ],
    }
}

/// The fraction of input `j`'s limits available at surge speed `u` [m/s]:
/// `min(1, max(fin_floor, (u / fin_speed)^2))`, or exactly 1 when `fin_speed_mps` is 0.
#[inline(always)]
pub fn authority<T: Num>(p: &SeaParams<T>, j: usize, u: T) -> T {
    let [_, _, _, _, v, floor] = input(p, j);
    let on = v.gt(T::zero());
    let v2 = T::select(on, v * v, T::one());
    let s = u * u / v2;
    let s = T::select(s.lt(floor), floor, s);
    let s = T::select(s.gt(T::one()), T::one(), s);
    T::select(on, s, T::one())
}

/// The limits `(low, high)` of input `j` at surge speed `u`.
#[inline(always)]
pub fn limits<T: Num>(p: &SeaParams<T>, j: usize, u: T) -> (T, T) {
    let [lo, hi, ..] = input(p, j);
    let s = authority(p, j, u);
    (lo * s, hi * s)
}

/// The command `x` of input `j` received at surge speed `u` as a deflection: `x / authority(u)`,
/// the input the same deflection gives at full authority (exactly `x` with constant limits). With
/// no authority left (0: `fin_floor` 0 at rest) a command other than 0 asks for more than any
/// deflection gives, so for the largest of its sign (`+-inf`, saturated next); 0 stays 0, NaN NaN.
#[inline(always)]
pub fn deflection<T: Num>(p: &SeaParams<T>, j: usize, x: T, u: T) -> T {
    let s = authority(p, j, u);
    let some = s.gt(T::zero());
    let inf = T::c(f64::INFINITY);
    let sign = T::select(x.gt(T::zero()), inf, T::select(x.lt(T::zero()), -inf, x));
    T::select(some, x / T::select(some, s, T::one()), sign)
}

/// The input that deflection `d` of input `j` delivers at surge speed `u`: `authority(u) d`
/// (exactly `d` with constant limits). For `d` within the full limits it lies within
/// [`limits`]`(u)`.
#[inline(always)]
pub fn moment<T: Num>(p: &SeaParams<T>, j: usize, d: T, u: T) -> T {
    authority(p, j, u) * d
}

/// `x` clamped to `[lo, hi]` (NaN stays NaN: a broken command is not hidden).
#[inline(always)]
pub fn clamp<T: Num>(x: T, lo: T, hi: T) -> T {
    let y = T::select(x.lt(lo), lo, x);
    T::select(y.gt(hi), hi, y)
}

/// Whether `x` lies outside `[lo, hi]` (lane mask).
#[inline(always)]
pub fn beyond<T: Num>(x: T, lo: T, hi: T) -> T::Mask {
    x.lt(lo) | x.gt(hi)
}

/// The three commands saturated at surge speed `u`.
#[inline(always)]
pub fn saturate<T: Num>(p: &SeaParams<T>, cmd: &[T; 3], u: T) -> [T; 3] {
    std::array::from_fn(|j| {
        let (lo, hi) = limits(p, j, u);
        clamp(cmd[j], lo, hi)
    })
}

/// `x` limited to move at most `rate_per_s * ts` from `prev` (`ts` [s]: the control period);
/// unchanged where the rate is infinite.
#[inline(always)]
pub fn rate_limit<T: Num>(p: &SeaParams<T>, j: usize, prev: T, x: T, ts: T) -> T {
    let rate = input(p, j)[2];
    let lim = T::select(rate.is_finite(), rate * ts, T::one());
    let d = clamp(x - prev, -lim, lim);
    T::select(rate.is_finite(), prev + d, x)
}

/// `exp(-h / lag_s)` of input `j`: the weight of the old value after `h` [s]; 0 without a lag.
#[inline(always)]
pub fn lag_decay<T: Num>(p: &SeaParams<T>, j: usize, h: T) -> T {
    let lag = input(p, j)[3];
    let on = lag.gt(T::zero());
    let safe = T::select(on, lag, T::one());
    T::select(on, (-h / safe).exp(), T::zero())
}

/// The lag's output `decay` of the way from `y0` to `target` (`decay` from [`lag_decay`]).
#[inline(always)]
pub fn lag<T: Num>(y0: T, target: T, decay: T) -> T {
    target + (y0 - target) * decay
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sea() -> SeaParams<f64> {
        SeaParams {
            u_min: -50.0,
            u_max: 100.0,
            u_rate: 200.0,
            u_lag_s: 0.5,
            q_min: -10.0,
            q_max: 10.0,
            q_fin_speed_mps: 1.5,
            q_fin_floor: 0.2,
            ..SeaParams::default()
        }
    }

    #[test]
    fn saturation_is_asymmetric_and_fins_lose_authority_at_low_speed() {
        let p = sea();
        assert_eq!(saturate(&p, &[150.0, 3.0, 1e9], 0.0), [100.0, 2.0, 1e9]);
        assert_eq!(
            saturate(&p, &[-80.0, -30.0, -1e9], 3.0),
            [-50.0, -10.0, -1e9]
        );
        // (0.75 / 1.5)^2 = 0.25 of the pitch limits; below the floor 0.2 at rest.
        assert_eq!(limits(&p, 1, 0.75), (-2.5, 2.5));
        assert_eq!(limits(&p, 1, -0.75), (-2.5, 2.5));
        assert_eq!(limits(&p, 1, 0.0), (-2.0, 2.0));
        assert_eq!(limits(&p, 1, 1.5), (-10.0, 10.0));
        assert_eq!(limits(&p, 0, 0.0), (-50.0, 100.0));
        assert!(saturate(&p, &[f64::NAN, 0.0, 0.0], 1.0)[0].is_nan());
        assert!(beyond(101.0f64, -50.0, 100.0) && !beyond(100.0f64, -50.0, 100.0));
    }

    /// A deflection is the command over the authority at the speed it is received at, and
    /// delivers the authority at the current speed times it: the same command back at the same
    /// speed, within the limits at any speed when it is within the full limits; with constant
    /// limits both are the identity, bit for bit; with no authority left, the largest deflection
    /// of the command's sign.
    #[test]
    fn a_deflection_delivers_the_authority_at_the_current_speed() {
        let p = sea();
        for &x in &[0.0, 1e-7, 2.2, -3.0, 17.5, -1234.5678] {
            for &u in &[0.0, 0.3, -0.75, 1.0, 3.0] {
                // tau_u has constant limits: the identity, exactly.
                assert_eq!(deflection(&p, 0, x, u).to_bits(), x.to_bits());
                assert_eq!(moment(&p, 0, x, u).to_bits(), x.to_bits());
                let d = deflection(&p, 1, x, u);
                assert!(
                    (moment(&p, 1, d, u) - x).abs() <= 1e-15 * x.abs(),
                    "{x} at {u}"
                );
                let d = clamp(d, -10.0, 10.0);
                for &v in &[0.0, 0.2, -0.75, 1.4, 2.0] {
                    let (lo, hi) = limits(&p, 1, v);
                    let m = moment(&p, 1, d, v);
                    assert!(
                        lo <= m && m <= hi,
                        "{x} received at {u}, delivered at {v}: {m}"
                    );
                }
            }
        }
        let mut rest = sea();
        rest.q_fin_floor = 0.0;
        assert_eq!(authority(&rest, 1, 0.0), 0.0);
        assert_eq!(deflection(&rest, 1, 3.0, 0.0), f64::INFINITY);
        assert_eq!(deflection(&rest, 1, -3.0, 0.0), f64::NEG_INFINITY);
        assert_eq!(deflection(&rest, 1, 0.0, 0.0), 0.0);
        assert!(deflection(&rest, 1, f64::NAN, 0.0).is_nan());
        assert_eq!(
            moment(&rest, 1, clamp(f64::INFINITY, -10.0, 10.0), 0.0),
            0.0
        );
    }

    #[test]
    fn rate_limit_moves_at_most_rate_times_period() {
        let p = sea();
        assert_eq!(rate_limit(&p, 0, 0.0, 100.0, 0.05), 10.0);
        assert_eq!(rate_limit(&p, 0, 0.0, -100.0, 0.05), -10.0);
        assert_eq!(rate_limit(&p, 0, 0.0, 3.0, 0.05), 3.0);
        // No rate limit: the value itself, exactly.
        assert_eq!(rate_limit(&p, 2, 0.1, 1234.5678, 0.05), 1234.5678);
    }

    /// Stepping the lag in pieces of `h` gives the closed form `1 - exp(-t/T)` of the step
    /// response, whatever `h`.
    #[test]
    fn lag_step_response_is_the_closed_form_at_any_step() {
        let p = sea();
        for &h in &[0.001, 0.01, 0.05] {
            let a = lag_decay(&p, 0, h);
            let mut y = 0.0;
            let n = (2.0 / h) as usize;
            for i in 1..=n {
                y = lag(y, 1.0, a);
                let t = i as f64 * h;
                assert!(
                    (y - (1.0 - (-t / 0.5f64).exp())).abs() < 1e-12,
                    "h {h} t {t}"
                );
            }
        }
        assert_eq!(lag_decay(&p, 1, 0.01), 0.0);
        assert_eq!(lag(3.0, 7.0, 0.0), 7.0);
    }
}
