//! The pack driver: integrates a list of instances `L::LANES` at a time, one instance per SIMD
//! lane, through the same [`dynamics_at`] as the scalar [`Simulation`](super::Simulation).
//!
//! Each lane keeps its own step index and [`Track`] (currents, accumulator), and a lane whose run
//! ends takes the next instance of the list at once, so a pack never waits for its slowest member.
//! The rules that end a run ([`Track::at_point`], [`Track::stage_breach`]) are the scalar driver's,
//! applied lane by lane, and every lane operation is the scalar one: an instance's outcome is
//! bit-identical to [`super::simulate`]'s, whatever lane it ran in and whoever its neighbours were
//! (tested below and in the integration tests).

use super::{
    dynamics_at, initial_state, rk4_step, state, Instance, Outcome, PointView, Setup, State,
    TimeTerms, Track,
};
use crate::law::MAX_LAW_DRAWS;
use crate::model::{Disturbance, Vehicle};
use crate::real::lanes::{from_fn, MAX_LANES};
use crate::real::Mask as _;
use crate::sea::SeaParams;
use crate::{Num, Real};

/// What one lane is doing.
struct Lane<S: Real> {
    /// Index of its instance in the list.
    index: usize,
    track: Track<S>,
    /// Whether its current step point has been observed ([`Track::at_point`]).
    checked: bool,
    /// Whether it still runs an instance (false once the list is exhausted).
    active: bool,
}

/// Runs every instance to its end, `L::LANES` at a time; the outcomes in list order.
pub fn simulate_pack<L: Num>(
    setup: &Setup<L::Scalar>,
    instances: &[Instance<L::Scalar>],
) -> Vec<Outcome> {
    assert!(L::LANES <= MAX_LANES, "packs of at most {MAX_LANES} lanes");
    let mut outcomes: Vec<Option<Outcome>> = vec![None; instances.len()];
    if instances.is_empty() {
        return Vec::new();
    }
    let dt = setup.dt;
    let half = dt / L::Scalar::c(2.0);
    let mut next = 0usize;
    let mut lanes: Vec<Lane<L::Scalar>> = Vec::with_capacity(L::LANES);
    let mut x = State::<L>::from_element(L::zero());
    for i in 0..L::LANES {
        // Lanes beyond the list's length idle on a copy of its last instance.
        let index = next.min(instances.len() - 1);
        let active = next < instances.len();
        next += 1;
        load(setup, &instances[index], &mut x, i);
        lanes.push(Lane {
            index,
            track: Track::new(setup, &instances[index]),
            checked: false,
            active,
        });
    }
    assert!(
        !setup.sea.sampled(),
        "a sampled controller runs through sim::sampled, one instance at a time"
    );
    type Gathered<L> = (Vehicle<L>, Disturbance<L>, SeaParams<L>, [L; MAX_LAW_DRAWS]);
    let gather = |lanes: &[Lane<L::Scalar>]| -> Gathered<L> {
        let vehicle = Vehicle::from_array(std::array::from_fn(|p| {
            from_fn(|i| instances[lanes[i].index].vehicle.to_array()[p])
        }));
        let sea = SeaParams::from_array(std::array::from_fn(|p| {
            from_fn(|i| instances[lanes[i].index].sea.to_array()[p])
        }));
        let draws = std::array::from_fn(|p| from_fn(|i| instances[lanes[i].index].law_draw[p]));
        (
            vehicle,
            Disturbance::gather(|i| &instances[lanes[i].index].disturbance),
            sea,
            draws,
        )
    };
    let (mut vehicle, mut dist, mut sea, mut draws) = gather(&lanes);
    let six_dof = setup.plant.prepare::<L>();
    let six_dof = six_dof.as_ref();
    let time_of =
        |lanes: &[Lane<L::Scalar>]| -> L { from_fn(|i| L::Scalar::of_u32(lanes[i].track.k) * dt) };
    let mut t = time_of(&lanes);
    let mut now = TimeTerms::at(setup, &dist, t);

    while lanes.iter().any(|l| l.active) {
        let gm: [L; 5] = std::array::from_fn(|c| from_fn(|i| lanes[i].track.gm.x[c]));
        let vcs: Vec<[L::Scalar; 3]> = lanes.iter().map(|l| l.track.current()).collect();
        let vc: [L; 3] = std::array::from_fn(|c| from_fn(|i| vcs[i][c]));
        let ev = dynamics_at(setup, &vehicle, six_dof, &sea, &draws, &now, &gm, &vc, &x);
        // Observe the step point in every lane that has not yet; a lane whose run ends there
        // takes the next instance, and the pack is evaluated again for it.
        let mut refilled = false;
        for (i, lane) in lanes.iter_mut().enumerate() {
            if !lane.active || lane.checked {
                continue;
            }
            let xi = State::<L::Scalar>::from_fn(|c, _| x[c].lane(i));
            let lane_of = |a: [L; 3]| a.map(|v| v.lane(i));
            let view = PointView {
                z: lane_of(ev.z),
                beta: lane_of(ev.beta),
                tau: lane_of(ev.tau),
                tau_cmd: lane_of(ev.tau_cmd),
                saturated: ev
                    .saturated
                    .map(|m| std::array::from_fn(|j| (L::bits(m[j]) >> i) & 1 == 1)),
                breached: ev.breach_bits(i),
            };
            let end = lane.track.at_point(setup, &xi, &view);
            match end {
                None => lane.checked = true,
                Some(outcome) => {
                    outcomes[lane.index] = Some(outcome);
                    refill(setup, instances, &mut next, lane, &mut x, i);
                    refilled = true;
                }
            }
        }
        if refilled {
            (vehicle, dist, sea, draws) = gather(&lanes);
            t = time_of(&lanes);
            now = TimeTerms::at(setup, &dist, t);
            continue;
        }

        // One RK4 step of the whole pack ([`rk4_step`], which never stops early here); a lane
        // breached at an inner stage ends there.
        let mid = TimeTerms::at(setup, &dist, t + L::splat(half));
        let end = TimeTerms::at(setup, &dist, t + L::splat(dt));
        let mut ended = [false; MAX_LANES];
        let stepped = rk4_step(
            |ts, xs| {
                let at_end = ts.eq_mask(end.t).all();
                let tt = if at_end { &end } else { &mid };
                let e = dynamics_at(setup, &vehicle, six_dof, &sea, &draws, tt, &gm, &vc, xs);
                if e.any_breach() {
                    let frac = L::Scalar::c(if at_end { 1.0 } else { 0.5 });
                    for (i, lane) in lanes.iter_mut().enumerate() {
                        let bits = e.breach_bits(i);
                        if lane.active && !ended[i] && bits != 0 {
                            outcomes[lane.index] = Some(lane.track.stage_breach(setup, bits, frac));
                            ended[i] = true;
                        }
                    }
                }
                Ok::<_, std::convert::Infallible>(e.dx)
            },
            t,
            &x,
            ev.dx,
            L::splat(dt),
        );
        x = stepped.unwrap_or_else(|(_, never)| match never {});

        let mut refilled = false;
        for (i, lane) in lanes.iter_mut().enumerate() {
            if !lane.active {
                continue;
            }
            if ended[i] {
                refill(setup, instances, &mut next, lane, &mut x, i);
                refilled = true;
            } else {
                lane.track.advance();
                lane.checked = false;
            }
        }
        if refilled {
            (vehicle, dist, sea, draws) = gather(&lanes);
        }
        let t_next = time_of(&lanes);
        // The next step point's terms are stage 4's where the times agree (the scalar driver's
        // caching; equal values either way).
        now = if !refilled && t_next.eq_mask(end.t).all() {
            end
        } else {
            TimeTerms::at(setup, &dist, t_next)
        };
        t = t_next;
    }
    outcomes
        .into_iter()
        .map(|o| o.expect("every instance ran to its end"))
        .collect()
}

/// Puts instance `inst`'s initial state into lane `i` of `x`.
fn load<L: Num>(setup: &Setup<L::Scalar>, inst: &Instance<L::Scalar>, x: &mut State<L>, i: usize) {
    let x0 = initial_state(setup, inst);
    for c in 0..state::N {
        x[c] = x[c].with_lane(i, x0[c]);
    }
}

/// Gives lane `i` the next instance of the list, or idles it when there is none.
fn refill<L: Num>(
    setup: &Setup<L::Scalar>,
    instances: &[Instance<L::Scalar>],
    next: &mut usize,
    lane: &mut Lane<L::Scalar>,
    x: &mut State<L>,
    i: usize,
) {
    if *next < instances.len() {
        lane.index = *next;
        lane.track = Track::new(setup, &instances[*next]);
        lane.checked = false;
        load(setup, &instances[*next], x, i);
        *next += 1;
    } else {
        lane.active = false;
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::real::lanes::{PackF32, PackF64};
    use crate::scenario::{paper_instance, paper_setup};
    use crate::sim::simulate;

    /// A varied list: perturbed masses and starts, quadratic damping, lift terms, Gauss-Markov currents, an infeasible start and
    /// runs that end early (breach, divergence) next to runs that reach the horizon.
    fn instances() -> Vec<Instance<f64>> {
        (0..23u32)
            .map(|s| {
                let mut inst = paper_instance();
                inst.sample = s;
                let f = (s as f64 * 0.7).sin();
                inst.vehicle.m11 *= 1.0 + 0.05 * f;
                inst.vehicle.d22 *= 1.0 - 0.2 * (s as f64 * 1.3).cos();
                if s % 2 == 0 {
                    // Quadratic damping on every other lane, zero on the rest.
                    inst.vehicle.d11q = 5.0 * (1.0 + f);
                    inst.vehicle.d22q = 40.0;
                    inst.vehicle.d33q = 30.0 + s as f64;
                    inst.vehicle.d55q = 3.0;
                    inst.vehicle.d66q = 2.0 + 0.1 * s as f64;
                }
                if s % 3 == 1 {
                    // Lift terms (REMUS-like signs) on every third lane.
                    let v = &mut inst.vehicle;
                    (v.y_uv, v.y_ur, v.z_uw, v.z_uq) = (-28.6 * (1.0 + f), 6.15, -28.6, -6.15);
                    (v.m_uw, v.m_uq, v.n_uv, v.n_ur) = (-10.6, -3.92, 10.6 + f, -3.92);
                }
                inst.eta0[0] += 2.0 * f;
                inst.eta0[4] += 0.3 * (s as f64 * 0.4).cos();
                inst.nu0[0] = 0.2 * f;
                if s % 3 == 0 {
                    for c in &mut inst.disturbance.channels {
                        c.gm_sigma = 0.3;
                        c.gm_tau = 2.0;
                    }
                }
                if s % 5 == 1 {
                    inst.disturbance.channels[2].sines[0].amp = 0.0;
                }
                if s == 7 {
                    inst.eta0[0] = 40.0; // outside the rho funnel at t = 0
                }
                if s == 11 {
                    inst.vehicle.m11 *= 1.5; // leaves the tan funnel early
                }
                inst
            })
            .collect()
    }

    fn check<L: Num>(controller: &str, steps: u32, take: usize) {
        let mut setup = paper_setup(controller);
        setup.steps = steps;
        setup.seed = 42;
        let setup = setup.cast::<L::Scalar>();
        let list: Vec<_> = instances()
            .iter()
            .take(take)
            .map(|i| i.cast::<L::Scalar>())
            .collect();
        assert_packs_equal_alone(
            controller,
            &list,
            |l| simulate_pack::<L>(&setup, l),
            |inst| simulate(&setup, inst, None).0,
        );
    }

    /// Lane independence, for any pack driver: every outcome of `packed(list)` is bit for bit the
    /// instance's run `alone`, also with the list reversed (other lanes, other neighbours), and a
    /// list of 20 or more shows more than one kind of end.
    pub(crate) fn assert_packs_equal_alone<S: Real>(
        controller: &str,
        list: &[Instance<S>],
        packed: impl Fn(&[Instance<S>]) -> Vec<Outcome>,
        alone: impl Fn(&Instance<S>) -> Outcome,
    ) {
        let forward = packed(list);
        assert_eq!(forward.len(), list.len());
        let mut ends = std::collections::BTreeSet::new();
        for (i, inst) in list.iter().enumerate() {
            let one = alone(inst);
            // Debug text compares NaN fields too; every float is printed exactly.
            assert_eq!(
                format!("{:?}", forward[i]),
                format!("{one:?}"),
                "{controller}, instance {i}"
            );
            ends.insert(format!("{:?}", one.status));
        }
        assert!(
            ends.len() >= 2 || list.len() < 20,
            "{controller}: one kind of end only: {ends:?}"
        );
        let mut rev = list.to_vec();
        rev.reverse();
        let back = packed(&rev);
        for (i, o) in back.iter().rev().enumerate() {
            assert_eq!(format!("{o:?}"), format!("{:?}", forward[i]));
        }
    }

    #[test]
    fn f64_packs_equal_scalar_runs_bit_for_bit() {
        for c in ["tblf", "log_blf", "ft_quadratic", "backstepping", "los_pid"] {
            check::<PackF64>(c, 400, 23);
        }
        check::<PackF64>("tblf", 50, 2); // fewer instances than lanes
        check::<PackF64>("tblf", 50, 0);
    }

    #[test]
    fn f32_packs_equal_scalar_runs_bit_for_bit() {
        for c in [
            "tblf",
            "log_blf",
            "ft_quadratic",
            "backstepping",
            "open_loop",
            "los_pid",
        ] {
            check::<PackF32>(c, 400, 23);
        }
        check::<PackF32>("tblf", 50, 5);
    }
}
