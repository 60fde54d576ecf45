// The loop at sea: the twin of src/sea (actuator.rs, sensor.rs, current.rs) and of the sampled
// loop's actuator chain (`Actuators` of src/sim/sampled.rs). The per-sample parameters are read
// from `instances[inst].sea` where used, the loop's state lives in `states[inst]` (so that it is
// in the host's copy of a chunk and costs no registers between its uses).

// `actuator::input`: `(min, max, rate_per_s, lag_s, fin_speed_mps, fin_floor)` of input `j`.
fn actuator_input(inst: u32, j: u32) -> array<f32, 6> {
    let p = &instances[inst].sea;
    if (j == 0u) {
        return array<f32, 6>((*p).u_min, (*p).u_max, (*p).u_rate, (*p).u_lag_s, (*p).u_fin_speed_mps, (*p).u_fin_floor);
    } else if (j == 1u) {
        return array<f32, 6>((*p).q_min, (*p).q_max, (*p).q_rate, (*p).q_lag_s, (*p).q_fin_speed_mps, (*p).q_fin_floor);
    }
    return array<f32, 6>((*p).r_min, (*p).r_max, (*p).r_rate, (*p).r_lag_s, (*p).r_fin_speed_mps, (*p).r_fin_floor);
}

// `actuator::authority`: the fraction of input `j`'s limits available at surge speed `u`.
fn actuator_authority(inst: u32, j: u32, u: f32) -> f32 {
    let a = actuator_input(inst, j);
    let v = a[4];
    let floor = a[5];
    let on = v > 0.0;
    let v2 = select(1.0, v * v, on);
    var s = u * u / v2;
    s = select(s, floor, s < floor);
    s = select(s, 1.0, s > 1.0);
    return select(1.0, s, on);
}

// `actuator::limits`: `(low, high)` of input `j` at surge speed `u`.
fn actuator_limits(inst: u32, j: u32, u: f32) -> vec2<f32> {
    let a = actuator_input(inst, j);
    let s = actuator_authority(inst, j, u);
    return vec2<f32>(a[0] * s, a[1] * s);
}

// `actuator::deflection`: the command `x` of input `j` received at surge speed `u` as a
// deflection, `x / authority(u)` (with no authority left, the largest of its sign; 0 stays 0).
fn actuator_deflection(inst: u32, j: u32, x: f32, u: f32) -> f32 {
    let s = actuator_authority(inst, j, u);
    let some = s > 0.0;
    let inf = f32_inf();
    let sign = select(select(x, -inf, x < 0.0), inf, x > 0.0);
    return select(sign, x / select(1.0, s, some), some);
}

// `sampled::moments`: the inputs the deflections `defl` deliver at surge speed `u`,
// `authority(u) defl` per input (`actuator::moment`); without actuators the deflections.
fn actuators_moment(inst: u32, defl: array<f32, 3>, u: f32) -> array<f32, 3> {
    if (setups[si].actuators == 0u) {
        return defl;
    }
    return array<f32, 3>(actuator_authority(inst, 0u, u) * defl[0], actuator_authority(inst, 1u, u) * defl[1], actuator_authority(inst, 2u, u) * defl[2]);
}

// `actuator::clamp` (NaN stays NaN).
fn actuator_clamp(x: f32, lo: f32, hi: f32) -> f32 {
    let y = select(x, lo, x < lo);
    return select(y, hi, y > hi);
}

// `actuator::saturate`: the three commands saturated at surge speed `u`.
fn actuator_saturate(inst: u32, cmd: array<f32, 3>, u: f32) -> array<f32, 3> {
    let l0 = actuator_limits(inst, 0u, u);
    let l1 = actuator_limits(inst, 1u, u);
    let l2 = actuator_limits(inst, 2u, u);
    return array<f32, 3>(actuator_clamp(cmd[0], l0.x, l0.y), actuator_clamp(cmd[1], l1.x, l1.y), actuator_clamp(cmd[2], l2.x, l2.y));
}

// `actuator::rate_limit`: `x` moved at most `rate_per_s * ts` from `prev`.
fn actuator_rate_limit(inst: u32, j: u32, prev: f32, x: f32, ts: f32) -> f32 {
    let rate = actuator_input(inst, j)[2];
    let fin = is_finite(rate);
    let lim = select(1.0, rate * ts, fin);
    let d = actuator_clamp(x - prev, -lim, lim);
    return select(x, prev + d, fin);
}

// `actuator::lag_decay`: `exp(-h / lag_s)` of input `j`; 0 without a lag.
fn actuator_lag_decay(inst: u32, j: u32, h: f32) -> f32 {
    let lag = actuator_input(inst, j)[3];
    let on = lag > 0.0;
    let safe = select(1.0, lag, on);
    return select(0.0, exp_(-h / safe), on);
}

// `actuator::lag`: the lag's output `decay` of the way from `y0` to `target`.
fn actuator_lag(y0: f32, goal: f32, decay: f32) -> f32 {
    return goal + (y0 - goal) * decay;
}

// `sensor::group`: `(sigma, bias_sigma, bias_tau_s)` of sensor group `g`.
fn sensor_group(inst: u32, g: u32) -> vec3<f32> {
    let p = &instances[inst].sea;
    switch g {
        case 0u: { return vec3<f32>((*p).pos_sigma, (*p).pos_bias_sigma, (*p).pos_bias_tau_s); }
        case 1u: { return vec3<f32>((*p).depth_sigma, (*p).depth_bias_sigma, (*p).depth_bias_tau_s); }
        case 2u: { return vec3<f32>((*p).pitch_sigma, (*p).pitch_bias_sigma, (*p).pitch_bias_tau_s); }
        case 3u: { return vec3<f32>((*p).heading_sigma, (*p).heading_bias_sigma, (*p).heading_bias_tau_s); }
        case 4u: { return vec3<f32>((*p).vel_sigma, (*p).vel_bias_sigma, (*p).vel_bias_tau_s); }
        default: { return vec3<f32>((*p).rates_sigma, (*p).rates_bias_sigma, (*p).rates_bias_tau_s); }
    }
}

// `sensor::sensor_counter`: `32 j + 2 i + kind`, wrapping.
fn sensor_counter(j: u32, i: u32, kind: u32) -> u32 {
    return j * 32u + (2u * i + kind);
}

// `Sensors::noise`.
fn sensor_noise(inst: u32, counter: u32) -> f32 {
    return rng_normal(rng_words(setups[si].seed_lo, setups[si].seed_hi, STREAM_SENSOR, instances[inst].sample, counter));
}

// `Sensors::new`: no measurement yet, zero biases, the velocity scale factor drawn.
fn sensors_new(inst: u32) {
    for (var i = 0u; i < MEASURED_N; i = i + 1u) {
        states[inst].meas[i] = 0.0;
        states[inst].bias[i] = 0.0;
    }
    states[inst].vel_scale = 1.0;
    let s = instances[inst].sea.vel_scale_sigma;
    if (s != 0.0) {
        states[inst].vel_scale = 1.0 + s * sensor_noise(inst, sensor_counter(0u, SENSOR_SCALE_SLOT, 0u));
    }
}

// `Sensors::update`: every group due at plant step `k` updated from the true state `truth`
// (`states[inst].meas`, `.bias`).
fn sensors_update(inst: u32, dt: f32, k: u32, truth: array<f32, MEASURED_N>) {
    for (var i = 0u; i < MEASURED_N; i = i + 1u) {
        let g = SENSOR_GROUP_OF[i];
        let n = setups[si].sensor_steps[g];
        if (n == 0u || k % n != 0u) {
            continue;
        }
        let j = k / n;
        let gp = sensor_group(inst, g);
        let sigma = gp.x;
        let bias_sigma = gp.y;
        let bias_tau = gp.z;
        if (bias_sigma != 0.0) {
            let nb = sensor_noise(inst, sensor_counter(j, i, 1u));
            if (j == 0u) {
                states[inst].bias[i] = bias_sigma * nb;
            } else {
                let a = exp_(-(f32(n) * dt) / bias_tau);
                states[inst].bias[i] = a * states[inst].bias[i] + bias_sigma * sqrt(1.0 - a * a) * nb;
            }
        }
        let scale = select(1.0, states[inst].vel_scale, g == 4u);
        var m = scale * truth[i] + states[inst].bias[i];
        if (sigma != 0.0) {
            m = m + sigma * sensor_noise(inst, sensor_counter(j, i, 0u));
        }
        states[inst].meas[i] = m;
    }
}

// `Sensors::read`: the held measurement of every group with a rate, the truth of the others.
fn sensors_read(inst: u32, truth: array<f32, MEASURED_N>) -> array<f32, MEASURED_N> {
    var m: array<f32, MEASURED_N>;
    for (var i = 0u; i < MEASURED_N; i = i + 1u) {
        if (setups[si].sensor_steps[SENSOR_GROUP_OF[i]] > 0u) {
            m[i] = states[inst].meas[i];
        } else {
            m[i] = truth[i];
        }
    }
    return m;
}

// `Water::noise`.
fn water_noise(inst: u32, step: u32, c: u32) -> f32 {
    return rng_normal(rng_words(setups[si].seed_lo, setups[si].seed_hi, STREAM_WATER, instances[inst].sample, step * 2u + c));
}

// `Water::velocity`: the current's earth-fixed velocity from the variations `dev`.
fn water_velocity(inst: u32, dev: array<f32, 2>) -> array<f32, 3> {
    let p = &instances[inst].sea;
    let speed = (*p).current_speed_mps + dev[0];
    let ang = (*p).current_direction_rad + dev[1];
    return array<f32, 3>(speed * cos_(ang), speed * sin_(ang), (*p).current_vertical_mps);
}

// `Track::current`: the water current now (zero without `[current]`).
fn track_current(inst: u32, dev: array<f32, 2>) -> array<f32, 3> {
    if (setups[si].current != 0u) {
        return water_velocity(inst, dev);
    }
    return array<f32, 3>(0.0, 0.0, 0.0);
}

// `Water::new`: the variations at step 0, drawn from their stationary laws; and `vc` at step 0.
fn water_new(inst: u32) {
    let p = &instances[inst].sea;
    let sig = array<f32, 2>((*p).current_speed_sigma_mps, (*p).current_direction_sigma_rad);
    let tau = array<f32, 2>((*p).current_speed_tau_s, (*p).current_direction_tau_s);
    for (var c = 0u; c < 2u; c = c + 1u) {
        states[inst].water_dev[c] = 0.0;
        states[inst].water_a[c] = 0.0;
        states[inst].water_b[c] = 0.0;
        if (sig[c] != 0.0) {
            let a = exp_(-setups[si].dt / tau[c]);
            states[inst].water_a[c] = a;
            states[inst].water_b[c] = sig[c] * sqrt(1.0 - a * a);
            states[inst].water_dev[c] = sig[c] * water_noise(inst, 0u, c);
        }
    }
    states[inst].vc = track_current(inst, states[inst].water_dev);
}

// `Water::advance` from step `step` to `step + 1` (in `states[inst]`), and `vc` of the new step.
fn water_advance(inst: u32, step: u32) {
    for (var c = 0u; c < 2u; c = c + 1u) {
        let b = states[inst].water_b[c];
        if (b != 0.0) {
            states[inst].water_dev[c] = states[inst].water_a[c] * states[inst].water_dev[c] + b * water_noise(inst, step + 1u, c);
        }
    }
    if (setups[si].current != 0u) {
        states[inst].vc = water_velocity(inst, states[inst].water_dev);
    }
}

// `Actuators::new` (src/sim/sampled.rs): an empty delay line, the actuators at 0, the lag's
// decays over a step and half a step.
fn actuators_new(inst: u32) {
    for (var m = 0u; m < 3u * MAX_DELAY_SAMPLES; m = m + 1u) {
        states[inst].line[m] = 0.0;
    }
    states[inst].queued = 0u;
    states[inst].sat_bits = 0u;
    let half = setups[si].dt / 2.0;
    for (var j = 0u; j < 3u; j = j + 1u) {
        states[inst].lag_target[j] = 0.0;
        states[inst].deflection[j] = 0.0;
        states[inst].decay_full[j] = actuator_lag_decay(inst, j, setups[si].dt);
        states[inst].decay_half[j] = actuator_lag_decay(inst, j, half);
        states[inst].cmd[j] = 0.0;
        states[inst].z_meas[j] = 0.0;
    }
}

// `Actuators::sample`: `cmd` enters the delay line; the command due now, as a deflection at surge
// speed `u`, goes through the full limits (where they bind: `sat_bits`) and the rate limit
// (period `ts`) and becomes the lag's target. With no actuators in the study the due command is
// delivered as it is.
fn actuators_sample(inst: u32, cmd: array<f32, 3>, u: f32, ts: f32) {
    let delay = setups[si].delay_samples;
    var due = cmd;
    if (delay != 0u) {
        let queued = states[inst].queued;
        let arrived = queued == delay;
        due = array<f32, 3>(states[inst].line[0], states[inst].line[1], states[inst].line[2]);
        var q = queued;
        if (arrived) {
            for (var m = 0u; m < 3u * (delay - 1u); m = m + 1u) {
                states[inst].line[m] = states[inst].line[m + 3u];
            }
            q = q - 1u;
        }
        for (var j = 0u; j < 3u; j = j + 1u) {
            states[inst].line[3u * q + j] = cmd[j];
        }
        states[inst].queued = q + 1u;
        if (!arrived) {
            return; // nothing has arrived yet: the actuators stay at 0
        }
    }
    if (setups[si].actuators == 0u) {
        states[inst].lag_target = due;
        states[inst].deflection = due;
        return;
    }
    var bits = 0u;
    for (var j = 0u; j < 3u; j = j + 1u) {
        let a = actuator_input(inst, j);
        let d = actuator_deflection(inst, j, due[j], u);
        if (d < a[0] || d > a[1]) {
            bits = bits | (1u << j);
        }
        let sat = actuator_clamp(d, a[0], a[1]);
        let tgt = actuator_rate_limit(inst, j, states[inst].lag_target[j], sat, ts);
        states[inst].lag_target[j] = tgt;
        // The lag's output is continuous; without a lag it is the target at once
        // (`Actuators::decay_zero`: exp(-0/T), 1 with a lag, 0 without).
        let d0 = select(1.0, 0.0, states[inst].decay_full[j] == 0.0);
        states[inst].deflection[j] = actuator_lag(states[inst].deflection[j], tgt, d0);
    }
    states[inst].sat_bits = bits;
}

// `Actuators::at_stage`: the deflections half a step (`half`) or a whole step on.
fn actuators_at_stage(inst: u32, half: bool) -> array<f32, 3> {
    var out: array<f32, 3>;
    for (var j = 0u; j < 3u; j = j + 1u) {
        let d = select(states[inst].decay_full[j], states[inst].decay_half[j], half);
        out[j] = actuator_lag(states[inst].deflection[j], states[inst].lag_target[j], d);
    }
    return out;
}
