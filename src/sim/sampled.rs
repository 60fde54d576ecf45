//! The sampled loop (docs/model.md#14-the-loop-at-sea): the controller runs every
//! `Schedule::sample_steps` plant steps on what its sensors give, its command is delayed by
//! `delay_samples` samples, held (zero-order hold), and becomes the actuators' deflection, limited,
//! rate-limited and lagged; the plant integrates the input the deflection delivers at the current
//! speed ([`actuator::moment`], at every RK4 stage) on its own step `dt`.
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
    breach_bits, init_controller, law_at, plant_at, rk4_step, state, trace_row, Instance, Outcome,
    PointView, Setup, State, TimeTerms, TraceRow, Track,
};
use crate::law::MAX_LAW_DRAWS;
use crate::model::{Attitude, Disturbance, Vehicle};
use crate::real::lanes::{from_fn, MAX_LANES};
use crate::sea::sensor::{Sensors, MEASURED_N};
use crate::sea::{actuator, SeaParams, MAX_DELAY_SAMPLES};
use crate::{Num, Real};

/// The actuator chain of one run: the delay line, the rate limiter's last output and the lag, all
/// on the deflections ([`actuator::deflection`]; the inputs themselves with constant limits).
#[derive(Debug, Clone, Copy)]
pub struct Actuators<T> {
    /// Commands waiting out the delay, oldest first.
    line: [[T; 3]; MAX_DELAY_SAMPLES as usize],
    /// Commands in the line.
    queued: u32,
    /// The lag's input (the limited, rate-limited deflection of the last sample).
    pub target: [T; 3],
    /// The lag's output at the current step point: the deflection whose input the plant receives
    /// ([`moments`]).
    pub deflection: [T; 3],
    /// Whether each actuator saturated the command it received at the last sample (its
    /// deflection beyond the full limits: the command beyond the limits at the sample's speed;
    /// held to the next; false before the first command arrives and without actuators; for the
    /// 6-DOF plant, the commands its allocation clamped at the last sample): what `sat_frac`
    /// counts.
    pub saturated: [bool; 3],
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
            deflection: [T::zero(); 3],
            saturated: [false; 3],
            decay_full: std::array::from_fn(|j| actuator::lag_decay(&inst.sea, j, dt)),
            decay_half: std::array::from_fn(|j| actuator::lag_decay(&inst.sea, j, half)),
        }
    }

    /// A control sample: `cmd` enters the delay line; the command due now, as a deflection at
    /// surge speed `u`, goes through the full limits (whether they bind is
    /// [`Actuators::saturated`]) and the rate limit (period `ts`) and becomes the lag's target.
    /// With no actuators in the study the due command is delivered as it is.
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
            self.deflection = due;
            return;
        }
        for (j, &due_j) in due.iter().enumerate() {
            let [lo, hi, ..] = actuator::input(&inst.sea, j);
            let d = actuator::deflection(&inst.sea, j, due_j, u);
            self.saturated[j] = actuator::beyond(d, lo, hi);
            let sat_j = actuator::clamp(d, lo, hi);
            self.target[j] = actuator::rate_limit(&inst.sea, j, self.target[j], sat_j, ts);
            // The lag's output is continuous; without a lag it is the target at once.
            self.deflection[j] =
                actuator::lag(self.deflection[j], self.target[j], self.decay_zero(j));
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

    /// The deflections at the RK4 stage half a step (`half`) or a whole step on from the current
    /// point.
    #[inline]
    pub fn at_stage(&self, half: bool) -> [T; 3] {
        let d = if half {
            self.decay_half
        } else {
            self.decay_full
        };
        std::array::from_fn(|j| actuator::lag(self.deflection[j], self.target[j], d[j]))
    }

    /// The lag's output one plant step on.
    pub fn advance(&mut self) {
        self.deflection = self.at_stage(false);
    }
}

/// The inputs the deflections `defl` deliver at surge speed `u` ([`actuator::moment`], for one
/// instance or a pack): what the plant receives at a step point or an RK4 stage. Without actuators
/// in the study the deflections are the inputs.
#[inline(always)]
pub fn moments<L: Num>(
    setup: &Setup<L::Scalar>,
    sea: &SeaParams<L>,
    defl: &[L; 3],
    u: L,
) -> [L; 3] {
    if setup.sea.actuators {
        std::array::from_fn(|j| actuator::moment(sea, j, defl[j], u))
    } else {
        *defl
    }
}

/// One run's loop state beside the augmented state: bookkeeping, sensors, actuators and what
/// the controller last computed.
struct LoopLane<S: Real> {
    /// Index of its instance in the list.
    index: usize,
    /// Whether it runs an instance (false once it ended, until it is refilled).
    active: bool,
    track: Track<S>,
    sensors: Sensors<S>,
    act: Actuators<S>,
    /// The controller's last command and measured errors, held between samples.
    cmd: [S; 3],
    z_meas: [S; 3],
    /// The controller's state update due after this step point: the derivatives of
    /// `alpha_c, lambda_hat, h_hat`, the filter inputs `alpha_m`, and a law file's next states.
    #[allow(clippy::type_complexity)]
    pending: Option<([S; 9], Option<[S; 3]>, Option<[S; 9]>)>,
    rows: Option<Vec<TraceRow>>,
}

impl<S: Real> LoopLane<S> {
    fn new(setup: &Setup<S>, inst: &Instance<S>, index: usize, traced: bool) -> Self {
        LoopLane {
            index,
            active: true,
            track: Track::new(setup, inst),
            sensors: Sensors::new(&inst.sea, setup.seed, inst.sample),
            act: Actuators::new(inst, setup.dt),
            cmd: [S::zero(); 3],
            z_meas: [S::zero(); 3],
            pending: None,
            rows: traced.then(Vec::new),
        }
    }
}

/// A per-lane input of the plant step (the current, the deflections at a stage).
type LaneInput<'a, S> = dyn Fn(&LoopLane<S>) -> [S; 3] + 'a;

/// The measured components `(x, y, z, theta, psi, u, v, w, q, r)` of a true state.
fn truth_of<S: Real>(x: &State<S>) -> [S; MEASURED_N] {
    std::array::from_fn(|c| x[state::ETA + c])
}

fn lane_state<L: Num>(x: &State<L>, i: usize) -> State<L::Scalar> {
    State::<L::Scalar>::from_fn(|c, _| x[c].lane(i))
}

fn set_lane<L: Num>(x: &mut State<L>, i: usize, xi: &State<L::Scalar>) {
    for c in 0..state::N {
        x[c] = x[c].with_lane(i, xi[c]);
    }
}

/// Runs one instance of a study with a sampled controller to its end (trace rows as
/// [`super::simulate`]'s).
pub fn simulate_sampled<T: Real>(
    setup: &Setup<T>,
    inst: &Instance<T>,
    trace_every: Option<u32>,
) -> (Outcome, Option<Vec<TraceRow>>) {
    run_sampled::<T>(setup, std::slice::from_ref(inst), trace_every)
        .pop()
        .expect("one instance, one result")
}

/// Runs every instance of a study with a sampled controller to its end, `L::LANES` at a time
/// (one instance per SIMD lane; `L` a scalar: one at a time), with a trace of every instance when
/// `trace_every` is given; the results in list order.
///
/// The controller's law, the time terms and the plant's RK4 stages are evaluated for the whole
/// pack; sensors, actuators and bookkeeping lane by lane with the scalar code. Every lane of a
/// pack is at a control sample at the same plant step: a lane whose run ends waits for the next
/// sample boundary of the pack before it takes the next instance (at most `sample_steps - 1`
/// idle steps). Every lane operation is the scalar one, so an instance's outcome is bit-identical
/// whatever lane it ran in and whoever its neighbours were (tested below).
pub fn run_sampled<L: Num>(
    setup: &Setup<L::Scalar>,
    instances: &[Instance<L::Scalar>],
    trace_every: Option<u32>,
) -> Vec<(Outcome, Option<Vec<TraceRow>>)> {
    let sched = setup.sea;
    let ns = sched.sample_steps;
    assert!(ns > 0, "a sampled controller");
    let dt = setup.dt;
    let ts = L::Scalar::of_u32(ns) * dt;
    let half = dt / L::Scalar::c(2.0);
    let every = trace_every.unwrap_or(1).max(1);
    let filter_decay: [L::Scalar; 3] =
        std::array::from_fn(|j| (-ts / setup.controller.effective_gains(j).kappa).exp());
    let mut results: Vec<Option<(Outcome, Option<Vec<TraceRow>>)>> = vec![None; instances.len()];
    if instances.is_empty() {
        return Vec::new();
    }
    let mut next = 0usize;
    let mut x = State::<L>::from_element(L::zero());
    let mut lanes: Vec<LoopLane<L::Scalar>> = Vec::with_capacity(L::LANES);
    for i in 0..L::LANES {
        // Lanes beyond the list's length idle on a copy of its last instance.
        let index = next.min(instances.len() - 1);
        let mut lane = LoopLane::new(setup, &instances[index], index, trace_every.is_some());
        lane.active = next < instances.len();
        next += 1;
        set_lane(&mut x, i, &super::initial_state(setup, &instances[index]));
        lanes.push(lane);
    }
    let gather = |lanes: &[LoopLane<L::Scalar>]| {
        let inst = |i: usize| &instances[lanes[i].index];
        let vehicle = Vehicle::from_array(std::array::from_fn(|p| {
            from_fn(|i| inst(i).vehicle.to_array()[p])
        }));
        let sea = SeaParams::from_array(std::array::from_fn(|p| {
            from_fn(|i| inst(i).sea.to_array()[p])
        }));
        let draws: [L; MAX_LAW_DRAWS] = std::array::from_fn(|p| from_fn(|i| inst(i).law_draw[p]));
        (
            vehicle,
            Disturbance::gather(|i| &inst(i).disturbance),
            sea,
            draws,
        )
    };
    let (mut vehicle, mut dist, mut sea_pack, mut draws) = gather(&lanes);
    // The 6-DOF plant, for the pack and for one lane's allocation.
    let six_dof = setup.plant.prepare::<L>();
    let six_dof_lane = setup.plant.prepare::<L::Scalar>();
    let lane3 = |a: &[L; 3], i: usize| -> [L::Scalar; 3] { a.map(|v| v.lane(i)) };
    let mut g = 0u32; // the pack's step count: every running lane has k = g (mod ns)
    while lanes.iter().any(|l| l.active) || next < instances.len() {
        let sample = g.is_multiple_of(ns);
        if sample && next < instances.len() {
            let mut refilled = false;
            for (i, lane) in lanes.iter_mut().enumerate() {
                if !lane.active && next < instances.len() {
                    *lane = LoopLane::new(setup, &instances[next], next, trace_every.is_some());
                    set_lane(&mut x, i, &super::initial_state(setup, &instances[next]));
                    next += 1;
                    refilled = true;
                }
            }
            if refilled {
                (vehicle, dist, sea_pack, draws) = gather(&lanes);
            }
        }
        let t: L = from_fn(|i| L::Scalar::of_u32(lanes[i].track.k) * dt);
        let now = TimeTerms::at(setup, &dist, t);
        let eta = state::eta(&x);
        let nu = state::nu(&x);
        let att = Attitude::of(eta[3], eta[4]);
        let z_true = super::funnel_errors(setup, &eta, &att, &now.pd);
        // The sensors due at this step point, in every running lane.
        if sched.sensors() {
            for (i, lane) in lanes.iter_mut().enumerate() {
                if lane.active {
                    let truth = truth_of(&lane_state(&x, i));
                    let sea = &instances[lane.index].sea;
                    lane.sensors.update(sea, &sched, dt, lane.track.k, &truth);
                }
            }
        }
        let mut breached = [0u32; MAX_LANES];
        if sample {
            // What each lane's controller reads: its sensors' held values, or the truth.
            let mut m = [L::zero(); MEASURED_N];
            for (i, lane) in lanes.iter_mut().enumerate() {
                let xi = lane_state(&x, i);
                let mi = lane.sensors.read(&sched, &truth_of(&xi));
                if lane.active && lane.track.k == 0 {
                    // The filter starts from what the controller measures. Where that is outside
                    // a funnel the barrier is undefined (its start is not finite): that channel
                    // keeps the start from the true state, and the law's breach at this sample
                    // ends the run as a measured barrier breach (not as a non-finite state).
                    let mut xm = xi;
                    init_controller(
                        setup,
                        &[mi[0], mi[1], mi[2], mi[3], mi[4]],
                        &[mi[5], mi[6], mi[7], mi[8], mi[9]],
                        &instances[lane.index].law_draw,
                        &mut xm,
                    );
                    let mut xi = xi;
                    for c in state::ALPHA_C..state::N {
                        if xm[c].is_finite() {
                            xi[c] = xm[c];
                        }
                    }
                    set_lane(&mut x, i, &xi);
                }
                for c in 0..MEASURED_N {
                    m[c] = m[c].with_lane(i, mi[c]);
                }
            }
            let eta_m = [m[0], m[1], m[2], m[3], m[4]];
            let nu_m = [m[5], m[6], m[7], m[8], m[9]];
            let att_m = Attitude::of(eta_m[3], eta_m[4]);
            let law = law_at(setup, &sea_pack, &draws, &now, &att_m, &eta_m, &nu_m, &x);
            for (i, lane) in lanes.iter_mut().enumerate() {
                if !lane.active {
                    continue;
                }
                breached[i] = breach_bits::<L>(&law.breached, i);
                lane.cmd = lane3(&law.tau, i);
                lane.z_meas = lane3(&law.z, i);
                let u = nu[0].lane(i);
                // The 6-DOF plant: the controller's computer allocates its demand at the surge
                // speed it measures, and the commands go out through the delay line; which
                // commands it clamped is the actuators' saturation (as `sat_bits` on the GPU).
                let out = match &six_dof_lane {
                    Some(p) => {
                        let a = p.allocate(&lane.cmd, nu_m[0].lane(i));
                        lane.act.saturated = a.saturated;
                        a.cmd
                    }
                    None => lane.cmd,
                };
                lane.act.sample(setup, &instances[lane.index], out, u, ts);
                lane.pending = Some((
                    law.dctrl.map(|v| v.lane(i)),
                    law.channels
                        .map(|ch| std::array::from_fn(|j| ch[j].alpha_m.lane(i))),
                    law.next.map(|n| n.map(|v| v.lane(i))),
                ));
            }
        }
        // The plant with the inputs the deflections deliver at each stage's surge speed (the
        // 6-DOF plant: with the commands of the deflections' slots); the controller's states are
        // constant in between. The first stage is evaluated here, before the step point's
        // bookkeeping (which changes only the controller's states), so that its delivered
        // inputs are the step point's.
        let gm: [L; 5] = std::array::from_fn(|c| from_fn(|i| lanes[i].track.gm.x[c]));
        // Per-lane values gathered into packs (fixed arrays: this runs once per plant step).
        let per_lane = |f: &LaneInput<'_, L::Scalar>| -> [L; 3] {
            let mut v = [[L::Scalar::zero(); 3]; MAX_LANES];
            for (slot, lane) in v.iter_mut().zip(&lanes) {
                *slot = f(lane);
            }
            std::array::from_fn(|j| from_fn(|i| v[i][j]))
        };
        let vc = per_lane(&|l| l.track.current());
        let with_gm = |det: [L; 5]| -> [L; 5] { std::array::from_fn(|c| det[c] + gm[c]) };
        let d = with_gm(now.d_det);
        let defl_now = per_lane(&|l| l.act.deflection);
        let defl_mid = per_lane(&|l| l.act.at_stage(true));
        let defl_end = per_lane(&|l| l.act.at_stage(false));
        let plant = |defl: &[L; 3], d: &[L; 5], xs: &State<L>| -> (State<L>, [L; 3]) {
            let mut dx = State::<L>::from_element(L::zero());
            if let Some(p) = &six_dof {
                let tau = super::six_dof::plant_at(p, xs, defl, d, &vc, &mut dx);
                return (dx, tau);
            }
            let eta = state::eta(xs);
            let nu = state::nu(xs);
            let att = Attitude::of(eta[3], eta[4]);
            let tau = moments(setup, &sea_pack, defl, nu[0]);
            let (eta_dot, nu_dot) = plant_at(setup, &vehicle, &att, &nu, &tau, d, &vc);
            for c in 0..5 {
                dx[state::ETA + c] = eta_dot[c];
                dx[state::NU + c] = nu_dot[c];
            }
            (dx, tau)
        };
        let (k1, delivered) = plant(&defl_now, &d, &x);
        // Each lane's step point: trace row, bookkeeping, the controller's state update.
        for (i, lane) in lanes.iter_mut().enumerate() {
            if !lane.active {
                continue;
            }
            let k = lane.track.k;
            let mut xi = lane_state(&x, i);
            let gm = lane.track.gm.x;
            let d: [L::Scalar; 5] = std::array::from_fn(|c| now.d_det[c].lane(i) + gm[c]);
            let vc = lane.track.current();
            let (zt, beta, pd) = (lane3(&z_true, i), lane3(&now.beta, i), lane3(&now.pd, i));
            let ti = t.lane(i);
            // What the plant receives at this point (the first stage's inputs, lane by lane the
            // scalar operations): the deflection at the true surge speed, or what the 6-DOF
            // plant's fins and propeller deliver.
            let tau = lane3(&delivered, i);
            let row = |lane: &LoopLane<L::Scalar>, xi: &State<L::Scalar>| {
                trace_row(
                    ti,
                    xi,
                    &tau,
                    &lane.cmd,
                    &zt,
                    &lane.z_meas,
                    &beta,
                    &pd,
                    &d,
                    &vc,
                )
            };
            let on_grid = k.is_multiple_of(every) || k == setup.steps;
            if on_grid && lane.rows.is_some() {
                let r = row(lane, &xi);
                lane.rows.iter_mut().for_each(|rows| rows.push(r));
            }
            let view = PointView {
                z: zt,
                beta,
                tau,
                tau_cmd: lane.cmd,
                saturated: Some(lane.act.saturated),
                breached: breached[i],
            };
            if let Some(outcome) = lane.track.at_point(setup, &xi, &view) {
                // The stop point of an early end is always in the trace.
                if !on_grid && lane.rows.is_some() {
                    let r = row(lane, &xi);
                    lane.rows.iter_mut().for_each(|rows| rows.push(r));
                }
                results[lane.index] = Some((outcome, lane.rows.take()));
                lane.active = false;
                continue;
            }
            // The controller's states advance once per sample.
            if let Some((_, _, Some(next))) = lane.pending {
                // A law file's states: its `on_sample` updates (or forward Euler of its `der`).
                lane.pending = None;
                for (c, v) in next.iter().enumerate() {
                    xi[state::ALPHA_C + c] = *v;
                }
                set_lane(&mut x, i, &xi);
            } else if let Some((dc, alpha_m, _)) = lane.pending.take() {
                if let Some(a) = alpha_m {
                    for j in 0..3 {
                        let c = state::ALPHA_C + j;
                        xi[c] = a[j] + (xi[c] - a[j]) * filter_decay[j];
                    }
                }
                for (c, dci) in dc.iter().enumerate().skip(3) {
                    xi[state::ALPHA_C + c] += ts * *dci;
                }
                set_lane(&mut x, i, &xi);
            }
        }
        if !lanes.iter().any(|l| l.active) {
            g += 1;
            continue;
        }
        let d_mid = with_gm(dist.deterministic(t + L::splat(half)));
        let d_end = with_gm(dist.deterministic(t + L::splat(dt)));
        let mut stage = 0;
        let stepped = rk4_step(
            |_, xs| {
                stage += 1;
                Ok::<_, std::convert::Infallible>(if stage == 3 {
                    plant(&defl_end, &d_end, xs).0
                } else {
                    plant(&defl_mid, &d_mid, xs).0
                })
            },
            t,
            &x,
            k1,
            L::splat(dt),
        );
        x = stepped.unwrap_or_else(|(_, never)| match never {});
        for lane in lanes.iter_mut().filter(|l| l.active) {
            lane.act.advance();
            lane.track.advance();
        }
        g += 1;
    }
    results
        .into_iter()
        .map(|r| r.expect("every instance ran to its end"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::lanes::{PackF32, PackF64};
    use crate::scenario::{paper_instance, paper_setup};
    use crate::sea::{Schedule, SeaParams, N_SENSOR_GROUPS};

    /// A varied list of at-sea instances: limits, lags, sensor noise and biases, currents, quadratic
    /// drag and lift, and
    /// runs that end early next to runs that reach the horizon.
    fn instances() -> Vec<Instance<f64>> {
        (0..21u32)
            .map(|s| {
                let mut inst = paper_instance();
                inst.sample = s;
                let f = (s as f64 * 0.7).sin();
                inst.vehicle.m11 *= 1.0 + 0.1 * f;
                if s % 3 == 2 {
                    // Quadratic drag and lift (REMUS-like) on every third lane.
                    let v = &mut inst.vehicle;
                    (v.d22q, v.d55q, v.y_uv, v.z_uw) = (131.0, 9.4, -28.6, -28.6 * (1.0 + f));
                    (v.z_uq, v.m_uw, v.m_uq, v.n_ur) = (-6.15, -10.6, -3.92 + f, -3.92);
                }
                inst.eta0[4] += 0.3 * (s as f64 * 0.4).cos();
                inst.sea = SeaParams {
                    u_min: -50.0 - 30.0 * f,
                    u_max: 100.0 + 500.0 * f.abs() * (s % 2) as f64,
                    u_lag_s: 0.5 * (s % 3) as f64,
                    u_rate: if s % 4 == 0 { 300.0 } else { f64::INFINITY },
                    q_min: -20.0,
                    q_max: 20.0 + 100.0 * (s % 2) as f64,
                    q_lag_s: 0.1,
                    q_fin_speed_mps: if s % 5 == 0 { 1.0 } else { 0.0 },
                    q_fin_floor: 0.3,
                    r_min: -200.0,
                    r_max: 200.0,
                    heading_sigma: 0.01 * (s % 3) as f64,
                    heading_bias_sigma: 0.02,
                    heading_bias_tau_s: 30.0,
                    vel_sigma: 0.02,
                    vel_scale_sigma: 0.01,
                    pos_bias_sigma: 0.5,
                    rates_sigma: 0.003,
                    current_speed_mps: 0.1 * (s % 4) as f64,
                    current_direction_rad: f,
                    current_speed_sigma_mps: 0.05,
                    current_direction_sigma_rad: 0.1,
                    ..SeaParams::default()
                };
                if s == 7 {
                    inst.eta0[0] = 40.0; // outside the rho funnel at t = 0
                }
                inst
            })
            .collect()
    }

    fn check<L: Num>(controller: &str, steps: u32, take: usize) {
        let mut setup = paper_setup(controller);
        setup.steps = steps;
        setup.seed = 42;
        setup.sea = Schedule {
            sample_steps: 5,
            delay_samples: 1,
            sensor_steps: [10, 10, 2, 2, 20, 2],
            actuators: true,
            current: true,
        };
        assert_eq!(setup.sea.sensor_steps.len(), N_SENSOR_GROUPS);
        let setup = setup.cast::<L::Scalar>();
        let list: Vec<_> = instances()
            .iter()
            .take(take)
            .map(|i| i.cast::<L::Scalar>())
            .collect();
        let outcomes =
            |rs: Vec<(Outcome, Option<Vec<TraceRow>>)>| rs.into_iter().map(|r| r.0).collect();
        crate::sim::pack::tests::assert_packs_equal_alone(
            controller,
            &list,
            |l| outcomes(run_sampled::<L>(&setup, l, None)),
            |inst| simulate_sampled(&setup, inst, None).0,
        );
    }

    /// The input delivered at a step point or an RK4 stage lies within the limits in force at
    /// that stage's speed, whatever the speed did since the command was received: fin-like yaw
    /// limits +-20 N m with a rate limit of 10 N m/s and a lag, pitch limits with a floor of 0 and
    /// no rate limit, under commands far past the limits while the speed falls from 2 m/s to
    /// astern and back within a few samples (a rate-limited moment could not follow such a fall).
    #[test]
    fn the_delivered_input_stays_within_the_limits_in_force_at_every_stage() {
        let mut setup = paper_setup("backstepping");
        setup.sea.actuators = true;
        let mut inst = paper_instance();
        inst.sea = SeaParams {
            q_min: -30.0,
            q_max: 30.0,
            q_fin_speed_mps: 1.0,
            q_fin_floor: 0.0,
            q_lag_s: 0.05,
            r_min: -20.0,
            r_max: 20.0,
            r_rate: 10.0,
            r_lag_s: 0.1,
            r_fin_speed_mps: 1.5,
            r_fin_floor: 0.1,
            ..SeaParams::default()
        };
        let (dt, ns) = (0.01, 2u32);
        let ts = ns as f64 * dt;
        let mut act = Actuators::new(&inst, dt);
        let mut fell = false;
        // A rate limit on the moment itself (saturated at the sample's limits, then limited).
        let mut moment_chain = 0.0f64;
        for s in 0..200u32 {
            let u_s = 2.0 * (0.15 * s as f64).cos() - 0.4;
            let cmd = [
                0.0,
                80.0 * (0.9 * s as f64).sin(),
                -50.0 * (0.05 * s as f64).sin(),
            ];
            let (lo, hi) = actuator::limits(&inst.sea, 2, u_s);
            let step = (cmd[2].clamp(lo, hi) - moment_chain).clamp(-10.0 * ts, 10.0 * ts);
            moment_chain += step;
            fell |= !(lo..=hi).contains(&moment_chain);
            act.sample(&setup, &inst, cmd, u_s, ts);
            for _ in 0..ns {
                let stages = [act.deflection, act.at_stage(true), act.at_stage(false)];
                for defl in &stages {
                    for k in 0..=40 {
                        let u = -2.5 + 0.125 * k as f64;
                        let tau = moments(&setup, &inst.sea, defl, u);
                        for (j, &tau_j) in tau.iter().enumerate().skip(1) {
                            let (lo, hi) = actuator::limits(&inst.sea, j, u);
                            assert!(
                                lo - 1e-12 <= tau_j && tau_j <= hi + 1e-12,
                                "sample {s}, input {j} at {u} m/s: {tau_j} outside [{lo}, {hi}]"
                            );
                        }
                    }
                }
                act.advance();
            }
        }
        assert!(
            fell,
            "the limits must shrink faster than a rate-limited moment can follow"
        );
        // Constant limits: the deflections are the inputs, bit for bit.
        let mut fixed = inst;
        (fixed.sea.q_fin_speed_mps, fixed.sea.r_fin_speed_mps) = (0.0, 0.0);
        let mut act = Actuators::new(&fixed, dt);
        act.sample(&setup, &fixed, [1.0, 12.3456789, -33.0], 0.37, ts);
        for defl in [act.deflection, act.target] {
            let tau = moments(&setup, &fixed.sea, &defl, -1.3);
            assert_eq!(tau.map(f64::to_bits), defl.map(f64::to_bits));
        }
        assert_eq!(act.target[1], 12.3456789);
    }

    #[test]
    fn sampled_packs_equal_scalar_runs_bit_for_bit() {
        for c in [
            "tblf",
            "log_blf",
            "ft_quadratic",
            "backstepping",
            "open_loop",
            "los_pid",
        ] {
            check::<PackF64>(c, 600, 21);
            check::<PackF32>(c, 600, 21);
        }
        check::<PackF64>("tblf", 50, 2);
        check::<PackF32>("tblf", 50, 0);
        // A horizon off the sample grid (53 steps, samples every 5): the first pack's 4 runs end
        // together at step 53 with instances left, so the whole pack idles to step 55 before it
        // takes the next ones.
        check::<PackF64>("tblf", 53, 9);
    }
}
