//! The sampled loop (docs/model.md#13-the-loop-at-sea): the controller runs every
//! `Schedule::sample_steps` plant steps on what its sensors give, its command is delayed by
//! `delay_samples` samples, held (zero-order hold), limited, rate-limited and lagged by the
//! actuators, and the plant integrates the delivered input with RK4 on its own step `dt`.
//!
//! The controller is a discrete-time system: at each sample it evaluates its law on the measured
//! state (the paper's continuous-time expressions at that instant), and its internal states then
//! advance once per sample period `Ts`: the DSC filter exactly for its held input,
//! `alpha_c <- alpha_m + (alpha_c - alpha_m) exp(-Ts/kappa)`, and the adaptive estimates by
//! forward Euler, `lambda_hat <- lambda_hat + Ts lambda_dot` (likewise `h_hat`). Between samples
//! those states are constant. Before the first delayed command arrives the actuators receive 0.
//!
//! The funnels are judged on the true errors at every plant step point; the controller's barrier
//! on its measured errors at its samples (a measured breach stops the run, where the law is
//! undefined; a true excursion it did not see is a funnel left, `breach_source = true`).

use super::{
    init_controller, law_at, plant_at, rk4_step, state, trace_row, Instance, Outcome, PointView,
    Setup, State, TimeTerms, TraceRow, Track,
};
use crate::model::Attitude;
use crate::sea::sensor::{Sensors, MEASURED_N};
use crate::sea::{actuator, MAX_DELAY_SAMPLES};
use crate::Real;

/// The actuator chain of one run: the delay line, the rate limiter's last output and the lag.
#[derive(Debug, Clone, Copy)]
pub struct Actuators<T> {
    /// Commands waiting out the delay, oldest first.
    line: [[T; 3]; MAX_DELAY_SAMPLES as usize],
    /// Commands in the line.
    queued: u32,
    /// The lag's input (the limited, rate-limited command of the last sample).
    pub target: [T; 3],
    /// The lag's output at the current step point: what the plant receives.
    pub delivered: [T; 3],
    /// `exp(-dt/T)` and `exp(-dt/(2T))` per input (0 without a lag).
    decay_full: [T; 3],
    decay_half: [T; 3],
}

impl<T: Real> Actuators<T> {
    pub fn new(inst: &Instance<T>, dt: T) -> Self {
        let half = dt / T::c(2.0);
        Actuators {
            line: [[T::zero(); 3]; MAX_DELAY_SAMPLES as usize],
            queued: 0,
            target: [T::zero(); 3],
            delivered: [T::zero(); 3],
            decay_full: std::array::from_fn(|j| actuator::lag_decay(&inst.sea, j, dt)),
            decay_half: std::array::from_fn(|j| actuator::lag_decay(&inst.sea, j, half)),
        }
    }

    /// A control sample: `cmd` enters the delay line, the command due now goes through the limits
    /// (at surge speed `u`) and the rate limit (period `ts`) and becomes the lag's target. With no
    /// actuators in the study the due command is delivered as it is.
    pub fn sample(&mut self, setup: &Setup<T>, inst: &Instance<T>, cmd: [T; 3], u: T, ts: T) {
        let delay = setup.sea.delay_samples;
        let due = if delay == 0 {
            Some(cmd)
        } else {
            let due = (self.queued == delay).then(|| self.line[0]);
            if self.queued == delay {
                self.line.copy_within(1..delay as usize, 0);
                self.queued -= 1;
            }
            self.line[self.queued as usize] = cmd;
            self.queued += 1;
            due
        };
        let Some(due) = due else {
            return; // nothing has arrived yet: the actuators stay at 0
        };
        if !setup.sea.actuators {
            self.target = due;
            self.delivered = due;
            return;
        }
        let sat = actuator::saturate(&inst.sea, &due, u);
        for (j, &sat_j) in sat.iter().enumerate() {
            self.target[j] = actuator::rate_limit(&inst.sea, j, self.target[j], sat_j, ts);
            // The lag's output is continuous; without a lag it is the target at once.
            self.delivered[j] =
                actuator::lag(self.delivered[j], self.target[j], self.decay_zero(j));
        }
    }

    /// `exp(-0/T)`: 1 with a lag, 0 without.
    fn decay_zero(&self, j: usize) -> T {
        if self.decay_full[j] == T::zero() {
            T::zero()
        } else {
            T::one()
        }
    }

    /// The delivered inputs at the RK4 stage `frac` (0, 1/2 or 1) of the step from the current
    /// point.
    #[inline]
    pub fn at_stage(&self, half: bool) -> [T; 3] {
        let d = if half {
            self.decay_half
        } else {
            self.decay_full
        };
        std::array::from_fn(|j| actuator::lag(self.delivered[j], self.target[j], d[j]))
    }

    /// The lag's output one plant step on.
    pub fn advance(&mut self) {
        self.delivered = self.at_stage(false);
    }
}

/// The true state's measured components `(x, y, z, theta, psi, u, v, w, q, r)`.
fn truth<T: Real>(x: &State<T>) -> [T; MEASURED_N] {
    std::array::from_fn(|i| x[state::ETA + i])
}

/// Runs one instance of a study with a sampled controller to its end (trace rows as
/// [`super::simulate`]'s).
pub fn simulate_sampled<T: Real>(
    setup: &Setup<T>,
    inst: &Instance<T>,
    trace_every: Option<u32>,
) -> (Outcome, Option<Vec<TraceRow>>) {
    let sched = setup.sea;
    let ns = sched.sample_steps;
    let dt = setup.dt;
    let ts = T::of_u32(ns) * dt;
    let half = dt / T::c(2.0);
    let mut x = super::initial_state(setup, inst);
    let mut track = Track::new(setup, inst);
    let mut sensors = Sensors::new(&inst.sea, setup.seed, inst.sample);
    let mut act = Actuators::new(inst, dt);
    let mut trace = trace_every.map(|_| Vec::new());
    let every = trace_every.unwrap_or(1).max(1);
    // The controller's last command and measured errors, held between samples.
    let mut cmd = [T::zero(); 3];
    let mut z_meas = [T::zero(); 3];
    let filter_decay: [T; 3] =
        std::array::from_fn(|j| (-ts / setup.controller.effective_gains(j).kappa).exp());
    loop {
        let k = track.k;
        let t = T::of_u32(k) * dt;
        let now = TimeTerms::at(setup, &inst.disturbance, t);
        let eta = state::eta(&x);
        let nu = state::nu(&x);
        let att = Attitude::of(eta[3], eta[4]);
        let z_true = super::funnel_errors(setup, &eta, &att, &now.pd);
        let vc = track.current(setup);
        let mut breached = 0u32;
        let mut dctrl = None;
        if sched.sensors() {
            sensors.update(&inst.sea, &sched, dt, k, &truth(&x));
        }
        if k.is_multiple_of(ns) {
            let m = sensors.read(&sched, &truth(&x));
            let eta_m = [m[0], m[1], m[2], m[3], m[4]];
            let nu_m = [m[5], m[6], m[7], m[8], m[9]];
            if k == 0 {
                init_controller(setup, &eta_m, &nu_m, &mut x);
            }
            let att_m = Attitude::of(eta_m[3], eta_m[4]);
            let law = law_at(setup, &now, &att_m, &eta_m, &nu_m, &x);
            breached = (0..3).fold(0, |b, j| b | (u32::from(law.breached[j]) << j));
            cmd = law.tau;
            z_meas = law.z;
            act.sample(setup, inst, cmd, nu[0], ts);
            dctrl = Some((law.dctrl, law.channels));
        }
        // The disturbance at the step point and at the stages (the Gauss-Markov part held).
        let gm = track.gm.x;
        let with_gm = |det: [T; 5]| -> [T; 5] { std::array::from_fn(|c| det[c] + gm[c]) };
        let d = with_gm(now.d_det);
        let row = |x: &State<T>, tau: &[T; 3]| {
            trace_row(
                t, x, tau, &cmd, &z_true, &z_meas, &now.beta, &now.pd, &d, &vc,
            )
        };
        let on_grid = k.is_multiple_of(every) || k == setup.steps;
        if let (Some(rows), true) = (trace.as_mut(), on_grid) {
            rows.push(row(&x, &act.delivered));
        }
        let view = PointView {
            z: z_true,
            beta: now.beta,
            tau: act.delivered,
            tau_cmd: cmd,
            breached,
        };
        if let Some(outcome) = track.at_point(setup, &x, &view) {
            // The stop point of an early end is always in the trace.
            if let (Some(rows), false) = (trace.as_mut(), on_grid) {
                rows.push(row(&x, &act.delivered));
            }
            return (outcome, trace);
        }
        // The controller's states advance once per sample.
        if let Some((dc, channels)) = dctrl {
            if let Some(ch) = channels {
                for j in 0..3 {
                    let a = ch[j].alpha_m;
                    x[state::ALPHA_C + j] = a + (x[state::ALPHA_C + j] - a) * filter_decay[j];
                }
            }
            for i in 3..9 {
                x[state::ALPHA_C + i] += ts * dc[i];
            }
        }
        // The plant with the delivered inputs; the controller's states are constant in between.
        let d_mid = with_gm(inst.disturbance.deterministic(t + half));
        let d_end = with_gm(inst.disturbance.deterministic(t + dt));
        let tau_mid = act.at_stage(true);
        let tau_end = act.at_stage(false);
        let plant = |tau: &[T; 3], d: &[T; 5], xs: &State<T>| -> State<T> {
            let eta = state::eta(xs);
            let nu = state::nu(xs);
            let att = Attitude::of(eta[3], eta[4]);
            let (eta_dot, nu_dot) = plant_at(setup, &inst.vehicle, &att, &nu, tau, d, &vc);
            let mut dx = State::<T>::from_element(T::zero());
            for c in 0..5 {
                dx[state::ETA + c] = eta_dot[c];
                dx[state::NU + c] = nu_dot[c];
            }
            dx
        };
        let k1 = plant(&act.delivered, &d, &x);
        let t_end = t + dt;
        let stepped = rk4_step(
            |tsg, xs| {
                Ok::<_, std::convert::Infallible>(if tsg == t_end {
                    plant(&tau_end, &d_end, xs)
                } else {
                    plant(&tau_mid, &d_mid, xs)
                })
            },
            t,
            &x,
            k1,
            dt,
        );
        x = stepped.unwrap_or_else(|(_, never)| match never {});
        act.advance();
        track.advance();
    }
}
