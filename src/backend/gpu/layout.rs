//! The structs shared with the shaders, declared once ([`gpu_structs!`]): `#[repr(C)]` bytemuck
//! structs here, and their WGSL declarations generated from the same list into the shader header
//! (a test reflects those with naga and checks every size and offset against these); the packers
//! from the CPU path's types and the unpacker to [`Outcome`].
//!
//! Only `f32`/`u32` scalars and fixed arrays of them: alignment 4 everywhere, so a WGSL struct in
//! the storage address space has exactly the C layout (no `vec3` padding). Booleans are `u32`
//! (0/1) and [`NONE_U32`] stands for `None`. Every float is the `f32` rounding of the `f64` value,
//! exactly what `Setup::cast::<f32>()` and `Instance::cast::<f32>()` give the CPU `f32` path, so
//! both paths integrate the same vehicles.

use crate::control::{ChannelGains, Law, Rbf, MAX_RBF_LEVELS};
use crate::law::{MAX_LAW_DRAWS, MAX_PARAMS};
use crate::model::disturbance::DISTURBANCE_CHANNELS;
use crate::model::{DisturbanceChannel, Funnel, Signal, Sine, Vehicle, MAX_SINES};
use crate::sea::sensor::MEASURED_N;
use crate::sea::{SeaParams, MAX_DELAY_SAMPLES, N_SENSOR_GROUPS};
use crate::sim::{
    state, Accumulator, DivergeCause, End, Instance, Limits, Outcome, Pending, Setup, Status,
    TraceRow,
};
use bytemuck::{Pod, Zeroable};

/// `None` of an `Option<u32>` in the shared structs.
pub const NONE_U32: u32 = u32::MAX;
/// `SetupGpu::law` of [`Law::Pattern`].
pub const LAW_PATTERN: u32 = 0;
/// `SetupGpu::law` of [`Law::OpenLoop`].
pub const LAW_OPEN_LOOP: u32 = 1;
/// `SetupGpu::law` of [`Law::File`] (its own module per law: `shader::source_for_file`).
pub const LAW_FILE: u32 = 3;
/// `SetupGpu::law` of [`Law::LosPid`] (its own module: `shader::source_for`).
pub const LAW_LOS_PID: u32 = 2;
/// `SetupGpu::loop_check`: a loop of this many iterations runs once on a driver that has cut the
/// invocation's loops (see `step_chunk` in `shaders/sim.wgsl`). Read from the buffer so that no
/// compiler can fold the loop away.
pub const LOOP_CHECK: u32 = 2;
/// Floats per trace row: t, state (the 5-DOF plant's and the controller's, `N_PAPER`), tau,
/// errors, beta, reference, disturbance, tau_cmd, errors_measured, current, then the 6-DOF
/// plant's states (`state::PHI ..`, 0 for the 5-DOF plant).
pub const TRACE_ROW: usize = TRACE_ROW_PAPER + state::N - state::N_PAPER;
/// Where the 6-DOF plant's states start in a trace row.
pub const TRACE_ROW_PAPER: usize =
    1 + state::N_PAPER + 3 + 3 + 3 + 3 + DISTURBANCE_CHANNELS + 3 + 3 + 3;

/// One field of a shared struct, as [`gpu_structs!`] records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldDef {
    pub name: &'static str,
    /// The Rust type as written (`f32`, `[SineGpu; MAX_SINES]`, ...).
    pub rust: &'static str,
    /// The WGSL type when it is not the translation of `rust` (`atomic<u32>`).
    pub wgsl_override: Option<&'static str>,
    pub docs: &'static [&'static str],
    /// `std::mem::offset_of!` of the field [bytes].
    pub offset: usize,
}

/// One shared struct: its name, docs, size and fields, in declaration order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StructDef {
    pub name: &'static str,
    pub docs: &'static [&'static str],
    /// `std::mem::size_of` [bytes].
    pub size: usize,
    pub fields: &'static [FieldDef],
}

/// Declares the shared structs once: each becomes a `#[repr(C)]` bytemuck struct here and an entry
/// of [`STRUCTS`], from which `shader::header` writes its WGSL declaration. A field added here
/// appears in the shader; a test reflects the generated WGSL with naga and checks every size and
/// offset against these.
macro_rules! gpu_structs {
    ($(
        $(#[doc = $doc:literal])*
        pub struct $name:ident {
            $(
                $(#[doc = $fdoc:literal])*
                pub $field:ident : $ty:ty $(as $wgsl:literal)?
            ),* $(,)?
        }
    )*) => {
        $(
            $(#[doc = $doc])*
            #[repr(C)]
            #[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
            pub struct $name {
                $( $(#[doc = $fdoc])* pub $field: $ty, )*
            }
        )*

        /// Every shared struct in declaration order (each after the structs it contains).
        pub const STRUCTS: &[StructDef] = &[$(
            StructDef {
                name: stringify!($name),
                docs: &[$($doc),*],
                size: std::mem::size_of::<$name>(),
                fields: &[$(
                    FieldDef {
                        name: stringify!($field),
                        rust: stringify!($ty),
                        wgsl_override: gpu_structs!(@override $($wgsl)?),
                        docs: &[$($fdoc),*],
                        offset: std::mem::offset_of!($name, $field),
                    }
                ),*],
            }
        ),*];
    };
    (@override $w:literal) => { Some($w) };
    (@override) => { None };
}

/// The shared structs, as one `gpu_structs!` list; a macro so that `SeaGpu` takes its fields from
/// the loop at sea's one list (`sea_fields!`): a parameter added there is a field here, in the
/// WGSL struct and in [`SeaGpu::from_params`].
macro_rules! shared_structs {
    ($($sf:ident : $skey:literal, $sunit:literal, $sdefault:expr, $slow:expr, $shigh:expr, $sopen:literal, $sdoc:literal;)*) => {
gpu_structs! {
    /// `Sine` of src/model/reference.rs.
    pub struct SineGpu {
        pub amp: f32,
        pub freq: f32,
        pub phase: f32,
    }

    /// `Signal` of src/model/reference.rs.
    pub struct SignalGpu {
        pub offset: f32,
        pub slope: f32,
        pub sines: [SineGpu; MAX_SINES],
    }

    /// `Funnel` of src/model/funnel.rs.
    pub struct FunnelGpu {
        pub beta_0: f32,
        pub beta_inf: f32,
        pub rate: f32,
        pub settle_band: f32,
    }

    /// `Pid` of src/control/los_pid.rs.
    pub struct PidGpu {
        pub kp: f32,
        pub ki: f32,
        pub kd: f32,
        pub tt_s: f32,
    }

    /// `LosPid` of src/control/los_pid.rs (zero unless the law is `LosPid`).
    pub struct LosPidGpu {
        pub lookahead_m: f32,
        pub approach_speed_mps: f32,
        pub max_pitch_rad: f32,
        /// Surge, pitch, heading.
        pub loops: [PidGpu; 3],
    }

    /// `ChannelGains` of src/control/mod.rs, as `Controller::effective_gains` returns them.
    pub struct GainsGpu {
        pub k: f32,
        pub k1: f32,
        pub kc: f32,
        pub kc1: f32,
        pub kappa: f32,
        pub kappa1: f32,
        pub k_lambda: f32,
        pub k_lambda1: f32,
        pub k_h: f32,
        pub k_h1: f32,
        pub l: f32,
        pub mlp_b: f32,
        pub eps: f32,
        pub lambda0: f32,
        pub h0: f32,
    }

    /// `Rbf` of src/control/mod.rs.
    pub struct RbfGpu {
        pub n_levels: u32,
        pub levels: [f32; MAX_RBF_LEVELS],
        pub width: f32,
    }

    /// `Vehicle` of src/model/vehicle.rs.
    pub struct VehicleGpu {
        pub m11: f32,
        pub m22: f32,
        pub m33: f32,
        pub m55: f32,
        pub m66: f32,
        pub d11: f32,
        pub d22: f32,
        pub d33: f32,
        pub d55: f32,
        pub d66: f32,
        pub rho_g_gml: f32,
        pub d11q: f32,
        pub d22q: f32,
        pub d33q: f32,
        pub d55q: f32,
        pub d66q: f32,
        pub y_uv: f32,
        pub y_ur: f32,
        pub z_uw: f32,
        pub z_uq: f32,
        pub m_uw: f32,
        pub m_uq: f32,
        pub n_uv: f32,
        pub n_ur: f32,
    }

    /// `Limits` of src/sim/mod.rs.
    pub struct LimitsGpu {
        pub max_abs_position_m: f32,
        pub max_speed_mps: f32,
        pub max_rate_radps: f32,
        pub max_abs_pitch_rad: f32,
    }

    /// `DisturbanceChannel` of src/model/disturbance.rs.
    pub struct DisturbanceChannelGpu {
        pub bias: f32,
        pub sines: [SineGpu; MAX_SINES],
        pub gm_sigma: f32,
        pub gm_tau: f32,
    }

    /// `Actuator` of src/model/six_dof.rs.
    pub struct ActuatorGpu {
        pub limit: f32,
        pub rate: f32,
        pub time_constant: f32,
    }

    /// `Propeller` of src/model/six_dof.rs.
    pub struct PropellerGpu {
        pub actuator: ActuatorGpu,
        pub diameter: f32,
        pub kt0: f32,
        pub kt_j: f32,
        pub kq0: f32,
        pub kq_j: f32,
        pub wake_factor: f32,
        pub thrust_deduction: f32,
        pub torque_scale: f32,
        pub inflow_relative: f32,
    }

    /// `Fin` of src/model/six_dof.rs.
    pub struct FinGpu {
        pub actuator: ActuatorGpu,
        pub area: f32,
        pub cl_delta: f32,
        pub cd_delta2: f32,
        pub x: f32,
        pub inflow: f32,
    }

    /// `SixDof` of src/model/six_dof.rs: its parameters and the mass matrices it prepares
    /// (6x6 row-major; `rb_gain` is `coriolis_rb`).
    pub struct SixDofGpu {
        pub m_rb: [f32; 36],
        pub m_a: [f32; 36],
        pub m_inv: [f32; 36],
        pub coriolis_added: [f32; 36],
        pub rb_gain: f32,
        pub rho: f32,
        pub gravity: f32,
        pub mass: f32,
        pub buoyancy: f32,
        pub r_g: [f32; 3],
        pub r_b: [f32; 3],
        pub damping_linear: [f32; 6],
        pub damping_fade: [f32; 6],
        pub damping_quadratic: [f32; 6],
        pub cf_cd: f32,
        pub cf_width: f32,
        pub cf_x0: f32,
        pub cf_dx: f32,
        pub cf_strips: u32,
        pub cf_dofs: [f32; 4],
        pub hull_area: f32,
        pub hull_cd0: f32,
        pub hull_cl_alpha: f32,
        pub hull_aspect: f32,
        pub hull_oswald: f32,
        pub hull_sway: f32,
        pub hull_arm: f32,
        pub propeller: PropellerGpu,
        pub rudder: FinGpu,
        pub stern_plane: FinGpu,
        pub current_tilt: f32,
    }

    /// What every instance of a batch shares (`Setup<f32>`), plus the batch's dispatch parameters.
    pub struct SetupGpu {
        pub reference: [SignalGpu; 3],
        pub funnels: [FunnelGpu; 3],
        /// `Controller::effective_gains` of (rho, theta, psi).
        pub gains: [GainsGpu; 3],
        pub rbf: RbfGpu,
        pub nominal: VehicleGpu,
        pub limits: LimitsGpu,
        pub open_loop_tau: [f32; 3],
        pub dt: f32,
        pub steps: u32,
        pub seed_lo: u32,
        pub seed_hi: u32,
        /// `Convention::sign`: +1 (paper) or -1 (mirrored).
        pub sign: f32,
        /// `LAW_PATTERN` or `LAW_OPEN_LOOP`.
        pub law: u32,
        /// `Barrier::code`: `BARRIER_TAN`, `BARRIER_LOG` or `BARRIER_QUADRATIC`.
        pub barrier: u32,
        pub finite_time: u32,
        pub mlp: u32,
        pub nominal_compensation: u32,
        pub exact_e1: u32,
        /// `Controller::has_barrier`.
        pub has_barrier: u32,
        /// Instances in this batch.
        pub n_instances: u32,
        /// Rows per trace slot.
        pub trace_cap: u32,
        /// Steps of the next `step_chunk` dispatch (rewritten by the host before each).
        pub chunk_steps: u32,
        /// Iterations of the loop-budget check of `step_chunk`: `LOOP_CHECK` (2).
        pub loop_check: u32,
        /// `Controller::rho_standoff_m` (the Pattern law's `rho_d`).
        pub rho_standoff_m: f32,
        /// `Schedule::sample_steps` (0: continuous controller, `step_chunk`; else
        /// `step_chunk_sampled`).
        pub sample_steps: u32,
        /// `Schedule::delay_samples` (at most `MAX_DELAY_SAMPLES`).
        pub delay_samples: u32,
        /// `Schedule::sensor_steps` per sensor group (0: the truth).
        pub sensor_steps: [u32; 6],
        /// `Schedule::sensors()`.
        pub sensors: u32,
        /// `Schedule::actuators`.
        pub actuators: u32,
        /// `Schedule::current`.
        pub current: u32,
        /// The `los_pid` law's parameters (read only by the module built for it,
        /// `shader::source_for(LAW_LOS_PID, _)`).
        pub los_pid: LosPidGpu,
        /// The first instance of this setup in the batch's instance list (a batch of several
        /// setups lays their instances out one setup after the other).
        pub first_instance: u32,
        /// Workgroups per setup, the same in every setup of a batch (setup `s` runs on the
        /// workgroups `s * groups_per_setup ..`; read from the first).
        pub groups_per_setup: u32,
        /// A law file's parameter values (`LawRef::params`, 0 past them), read by a module built
        /// with `shader::Params::FromSetup`; a parameter drawn per instance reads
        /// `InstanceGpu::law_draw` instead (`shader::law_file_part`).
        pub law_par: [f32; MAX_PARAMS],
        /// The 6-DOF plant (read only by a module built for it, `shader::source_for`'s
        /// `six_dof`; zero for the 5-DOF plant).
        pub six_dof: SixDofGpu,
        /// `Limits::max_abs_roll_rad` (the 6-DOF plant).
        pub max_abs_roll_rad: f32,
        /// 1 for the 6-DOF plant (`Plant::SixDof`), 0 for the 5-DOF plant.
        pub six_dof_plant: u32,
    }

    /// `SeaParams` of src/sea/mod.rs, field by field from `sea_fields!`.
    pub struct SeaGpu {
        $(#[doc = $sdoc] pub $sf: f32,)*
    }

    /// What varies per instance (`Instance<f32>`), plus where its trace goes.
    pub struct InstanceGpu {
        pub sample: u32,
        /// Trace slot, or `NONE_U32` for an untraced instance.
        pub trace_slot: u32,
        /// A trace row every `trace_every` steps (and at the last and the stop step point).
        pub trace_every: u32,
        pub vehicle: VehicleGpu,
        pub eta0: [f32; 5],
        pub nu0: [f32; 5],
        pub disturbance: [DisturbanceChannelGpu; DISTURBANCE_CHANNELS],
        /// The loop at sea's parameters.
        pub sea: SeaGpu,
        /// `Instance::law_draw`: the law parameters this instance draws, by draw slot.
        pub law_draw: [f32; MAX_LAW_DRAWS],
    }

    /// The integration state of one instance between dispatches (stays on the device).
    pub struct StateGpu {
        pub x: [f32; state::N_PAPER],
        /// `GaussMarkov`: current values, `a = exp(-dt/T)`, `b = sigma sqrt(1 - a^2)`.
        pub gm: [f32; DISTURBANCE_CHANNELS],
        pub gm_a: [f32; DISTURBANCE_CHANNELS],
        pub gm_b: [f32; DISTURBANCE_CHANNELS],
        /// Current step index.
        pub k: u32,
        /// `Water`: speed and direction variations at the current step, `a`, `b` of each.
        pub water_dev: [f32; 2],
        pub water_a: [f32; 2],
        pub water_b: [f32; 2],
        /// `Track::current` at the current step (`Water::velocity`, zero without `[current]`),
        /// kept here and read where used.
        pub vc: [f32; 3],
        /// `Sensors` (sampled loop): the held measurements, the biases, the velocity scale.
        pub meas: [f32; 10],
        pub bias: [f32; 10],
        pub vel_scale: f32,
        /// `Actuators` (sampled loop): the delay line (`MAX_DELAY_SAMPLES` commands of 3,
        /// oldest first) and how many it holds.
        pub line: [f32; 12],
        pub queued: u32,
        /// The lag's target and its output at the current step point: deflections
        /// (`actuator::deflection`; what the plant receives is `actuators_moment` of the output).
        pub lag_target: [f32; 3],
        pub deflection: [f32; 3],
        /// `exp(-dt/T)` and `exp(-dt/(2T))` per input (0 without a lag).
        pub decay_full: [f32; 3],
        pub decay_half: [f32; 3],
        /// `Actuators::saturated`: bit `j` set where actuator `j` saturated the command it
        /// received at the last sample.
        pub sat_bits: u32,
        /// The controller's last command and measured errors, held between samples.
        pub cmd: [f32; 3],
        pub z_meas: [f32; 3],
        /// The 6-DOF plant's states past `x` (`state::PHI ..`; unused by the 5-DOF plant; last,
        /// so that the other fields keep their offsets: moving them costs `sim_los_pid` 8 VGPRs
        /// on navi21).
        pub x6: [f32; 5],
        /// The 6-DOF kernels' RK4 running sum of the slopes through a step's stages (kept here,
        /// not in registers: `sim_step`; unused by the 5-DOF plant).
        pub rk4: [f32; state::N],
    }

    /// The outcome of one instance as the shader leaves it (read back): how it ended and the
    /// `Accumulator<f32>`, updated in place at every step point.
    pub struct OutcomeGpu {
        /// `Status::code`, or `NONE_U32` while the run goes on.
        pub status: u32,
        /// The breach mask (BarrierBreached) or `DivergeCause::code` (Diverged); 0 otherwise.
        pub detail: u32,
        /// Step of the event, or `NONE_U32` (no event: the run reached the horizon).
        pub event_k: u32,
        /// Fraction of dt of the event inside its step (0, 0.5 or 1).
        pub event_frac: f32,
        /// Step reached.
        pub k_end: u32,
        /// Trace rows written.
        pub trace_len: u32,
        pub peak_ratio: [f32; 3],
        pub first_violation: [u32; 3],
        pub outside_steps: [u32; 3],
        pub last_outside_band: [u32; 3],
        pub iae: [f32; 3],
        pub tau_peak: [f32; 3],
        pub tau_sq: [f32; 3],
        pub min_rho: f32,
        pub cmd_peak: [f32; 3],
        pub sat_steps: [u32; 3],
        /// `Accumulator::pending`: the step's `|z| dt` and `tau^2 dt`, and its bits (`j`:
        /// outside funnel `j`, `3 + j`: input `j` saturated), added at the step's end
        /// (`acc_commit`).
        pub pend_iae: [f32; 3],
        pub pend_tau_sq: [f32; 3],
        pub pend_bits: u32,
        /// `Accumulator::limit_peak`: position, pitch, speed, rate over their limits.
        pub limit_peak: [f32; 4],
        /// `Accumulator::roll_peak` (the 6-DOF plant).
        pub roll_peak: f32,
    }

    /// The control words of a batch, cleared before each `step_chunk`.
    pub struct ControlGpu {
        /// Instances still running after the dispatch.
        pub running: u32 as "atomic<u32>",
        /// Invocations whose loops the driver cut short (the chunk must be rerun, shorter).
        pub truncated: u32 as "atomic<u32>",
    }
}
    };
}
crate::sea_fields!(shared_structs);

/// The WGSL spelling of a Rust field type of [`STRUCTS`]: scalars as they are, `[T; N]` as
/// `array<T, N>` with `N` the header constant of the Rust one (`state::N_PAPER` is `STATE_N_PAPER`,
/// `DISTURBANCE_CHANNELS` is `DIST_CHANNELS`). `None` for a type the shaders cannot share.
pub fn wgsl_type(rust: &str) -> Option<String> {
    let t: String = rust.chars().filter(|c| !c.is_whitespace()).collect();
    if let Some(inner) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
        let (elem, len) = inner.rsplit_once(';')?;
        let len = match len {
            "state::N_PAPER" => "STATE_N_PAPER".to_string(),
            "state::N" => "STATE_N_FULL".to_string(),
            "DISTURBANCE_CHANNELS" => "DIST_CHANNELS".to_string(),
            "MAX_SINES" | "MAX_RBF_LEVELS" => len.to_string(),
            "MAX_PARAMS" => MAX_PARAMS.to_string(),
            "MAX_LAW_DRAWS" => MAX_LAW_DRAWS.to_string(),
            n if n.parse::<u32>().is_ok() => n.to_string(),
            _ => return None,
        };
        return Some(format!("array<{}, {len}>", wgsl_type(elem)?));
    }
    match t.as_str() {
        "f32" | "u32" => Some(t),
        s if STRUCTS.iter().any(|d| d.name == s) => Some(t),
        _ => None,
    }
}

/// The WGSL declarations of every shared struct (part of the generated shader header).
pub fn wgsl_structs() -> String {
    use std::fmt::Write;
    let mut w = String::new();
    for d in STRUCTS {
        for line in d.docs {
            let _ = writeln!(w, "//{line}");
        }
        let _ = writeln!(w, "struct {} {{", d.name);
        for f in d.fields {
            for line in f.docs {
                let _ = writeln!(w, "    //{line}");
            }
            let ty = f
                .wgsl_override
                .map(str::to_string)
                .or_else(|| wgsl_type(f.rust))
                .unwrap_or_else(|| panic!("{}.{}: no WGSL type for {}", d.name, f.name, f.rust));
            let _ = writeln!(w, "    {}: {ty},", f.name);
        }
        let _ = writeln!(w, "}}\n");
    }
    w
}

fn b(x: bool) -> u32 {
    x as u32
}

impl SineGpu {
    pub fn from_sine(s: &Sine<f32>) -> Self {
        SineGpu {
            amp: s.amp,
            freq: s.freq,
            phase: s.phase,
        }
    }
}

impl SignalGpu {
    pub fn from_signal(s: &Signal<f32>) -> Self {
        SignalGpu {
            offset: s.offset,
            slope: s.slope,
            sines: s.sines.map(|x| SineGpu::from_sine(&x)),
        }
    }
}

impl FunnelGpu {
    pub fn from_funnel(x: &Funnel<f32>) -> Self {
        FunnelGpu {
            beta_0: x.beta_0,
            beta_inf: x.beta_inf,
            rate: x.rate,
            settle_band: x.settle_band,
        }
    }
}

impl GainsGpu {
    pub fn from_gains(g: &ChannelGains<f32>) -> Self {
        GainsGpu {
            k: g.k,
            k1: g.k1,
            kc: g.kc,
            kc1: g.kc1,
            kappa: g.kappa,
            kappa1: g.kappa1,
            k_lambda: g.k_lambda,
            k_lambda1: g.k_lambda1,
            k_h: g.k_h,
            k_h1: g.k_h1,
            l: g.l,
            mlp_b: g.mlp_b,
            eps: g.eps,
            lambda0: g.lambda0,
            h0: g.h0,
        }
    }
}

impl RbfGpu {
    pub fn from_rbf(r: &Rbf<f32>) -> Self {
        RbfGpu {
            n_levels: r.n_levels.min(MAX_RBF_LEVELS as u32),
            levels: r.levels,
            width: r.width,
        }
    }
}

/// `VehicleGpu::from_vehicle`, field by field from the vehicle's one list (`vehicle_fields!`): a
/// parameter added there and not to `VehicleGpu` (or the reverse) does not compile.
macro_rules! vehicle_gpu_from {
    ($($f:ident : $unit:literal, $sign:ident, $doc:literal;)*) => {
        impl VehicleGpu {
            pub fn from_vehicle(v: &Vehicle<f32>) -> Self {
                VehicleGpu { $($f: v.$f,)* }
            }
        }
    };
}
crate::vehicle_fields!(vehicle_gpu_from);

/// `SeaGpu::from_params`, field by field from `sea_fields!` (as `VehicleGpu::from_vehicle`).
macro_rules! sea_gpu_from {
    ($($f:ident : $key:literal, $unit:literal, $default:expr, $low:expr, $high:expr, $open:literal, $doc:literal;)*) => {
        impl SeaGpu {
            pub fn from_params(p: &SeaParams<f32>) -> Self {
                SeaGpu { $($f: p.$f,)* }
            }
        }
    };
}
crate::sea_fields!(sea_gpu_from);

// The loop state's fixed arrays of `StateGpu` are sized for these.
const _: () = assert!(
    MEASURED_N == 10 && MAX_DELAY_SAMPLES == 4 && N_SENSOR_GROUPS == 6,
    "StateGpu/SetupGpu: resize meas, bias, line, sensor_steps"
);

impl LimitsGpu {
    pub fn from_limits(l: &Limits<f32>) -> Self {
        LimitsGpu {
            max_abs_position_m: l.max_abs_position_m,
            max_speed_mps: l.max_speed_mps,
            max_rate_radps: l.max_rate_radps,
            max_abs_pitch_rad: l.max_abs_pitch_rad,
        }
    }
}

impl DisturbanceChannelGpu {
    pub fn from_channel(c: &DisturbanceChannel<f32>) -> Self {
        DisturbanceChannelGpu {
            bias: c.bias,
            sines: c.sines.map(|s| SineGpu::from_sine(&s)),
            gm_sigma: c.gm_sigma,
            gm_tau: c.gm_tau,
        }
    }
}

impl SetupGpu {
    /// The setup as the shader reads it: `setup.cast::<f32>()`, the effective gains, the codes of
    /// law, barrier and convention. The batch fields (`n_instances`, `trace_cap`, `chunk_steps`)
    /// are left 0 for the caller.
    pub fn from_setup(setup: &Setup<f64>) -> Self {
        let s = setup.cast::<f32>();
        let c = &s.controller;
        let (law, open_loop_tau) = match c.law {
            Law::Pattern => (LAW_PATTERN, [0.0; 3]),
            Law::OpenLoop { tau } => (LAW_OPEN_LOOP, tau),
            Law::LosPid(_) => (LAW_LOS_PID, [0.0; 3]),
            Law::File(_) => (LAW_FILE, [0.0; 3]),
        };
        let los_pid = match c.law {
            Law::LosPid(g) => LosPidGpu {
                lookahead_m: g.lookahead_m,
                approach_speed_mps: g.approach_speed_mps,
                max_pitch_rad: g.max_pitch_rad,
                loops: g.loops.map(|l| PidGpu {
                    kp: l.kp,
                    ki: l.ki,
                    kd: l.kd,
                    tt_s: l.tt_s,
                }),
            },
            _ => LosPidGpu::zeroed(),
        };
        SetupGpu {
            reference: s.reference.axes.map(|a| SignalGpu::from_signal(&a)),
            funnels: s.funnels.channels.map(|x| FunnelGpu::from_funnel(&x)),
            gains: std::array::from_fn(|j| GainsGpu::from_gains(&c.effective_gains(j))),
            rbf: RbfGpu::from_rbf(&c.rbf),
            nominal: VehicleGpu::from_vehicle(&c.nominal),
            limits: LimitsGpu::from_limits(&s.limits),
            open_loop_tau,
            dt: s.dt,
            steps: s.steps,
            seed_lo: s.seed as u32,
            seed_hi: (s.seed >> 32) as u32,
            sign: s.convention.sign::<f32>(),
            law,
            barrier: c.barrier.code(),
            finite_time: b(c.finite_time),
            mlp: b(c.mlp),
            nominal_compensation: b(c.nominal_compensation),
            exact_e1: b(c.exact_e1),
            has_barrier: b(c.has_barrier()),
            n_instances: 0,
            trace_cap: 0,
            chunk_steps: 0,
            loop_check: LOOP_CHECK,
            rho_standoff_m: c.rho_standoff_m,
            sample_steps: s.sea.sample_steps,
            delay_samples: s.sea.delay_samples.min(MAX_DELAY_SAMPLES),
            sensor_steps: s.sea.sensor_steps,
            sensors: b(s.sea.sensors()),
            actuators: b(s.sea.actuators),
            current: b(s.sea.current),
            los_pid,
            first_instance: 0,
            groups_per_setup: 0,
            law_par: match c.law {
                Law::File(l) => std::array::from_fn(|k| l.param::<f32>(k)),
                _ => [0.0; MAX_PARAMS],
            },
            six_dof: setup
                .plant
                .six_dof()
                .map_or_else(SixDofGpu::zeroed, SixDofGpu::from_params),
            max_abs_roll_rad: s.limits.max_abs_roll_rad,
            six_dof_plant: b(setup.plant.six_dof().is_some()),
        }
    }
}

impl SixDofGpu {
    /// The 6-DOF plant as the shaders read it: `SixDof::<f32>::new(p)`'s numbers.
    pub fn from_params(p: &crate::model::six_dof::SixDofParams<f64>) -> Self {
        use crate::model::six_dof::{Actuator, Fin, SixDof};
        let s = SixDof::<f32>::new(p);
        let flat = |m: &[[f32; 6]; 6]| -> [f32; 36] { std::array::from_fn(|k| m[k / 6][k % 6]) };
        let act = |a: &Actuator<f32>| ActuatorGpu {
            limit: a.limit,
            rate: a.rate,
            time_constant: a.time_constant,
        };
        let fin = |f: &Fin<f32>| FinGpu {
            actuator: act(&f.actuator),
            area: f.area,
            cl_delta: f.cl_delta,
            cd_delta2: f.cd_delta2,
            x: f.x,
            inflow: f.inflow,
        };
        let q = &s.p;
        let pp = &q.propeller;
        SixDofGpu {
            m_rb: flat(&s.m_rb),
            m_a: flat(&s.m_a),
            m_inv: flat(&s.m_inv),
            coriolis_added: flat(&q.coriolis_added),
            rb_gain: q.coriolis_rb,
            rho: q.rho,
            gravity: q.gravity,
            mass: q.mass,
            buoyancy: q.buoyancy,
            r_g: q.r_g,
            r_b: q.r_b,
            damping_linear: q.damping_linear,
            damping_fade: q.damping_fade,
            damping_quadratic: q.damping_quadratic,
            cf_cd: q.crossflow.cd,
            cf_width: q.crossflow.width,
            cf_x0: q.crossflow.x0,
            cf_dx: q.crossflow.dx,
            cf_strips: q.crossflow.strips as u32,
            cf_dofs: q.crossflow.dofs,
            hull_area: q.hull.area,
            hull_cd0: q.hull.cd0,
            hull_cl_alpha: q.hull.cl_alpha,
            hull_aspect: q.hull.aspect,
            hull_oswald: q.hull.oswald,
            hull_sway: q.hull.sway,
            hull_arm: q.hull.arm,
            propeller: PropellerGpu {
                actuator: act(&pp.actuator),
                diameter: pp.diameter,
                kt0: pp.kt0,
                kt_j: pp.kt_j,
                kq0: pp.kq0,
                kq_j: pp.kq_j,
                wake_factor: pp.wake_factor,
                thrust_deduction: pp.thrust_deduction,
                torque_scale: pp.torque_scale,
                inflow_relative: pp.inflow_relative,
            },
            rudder: fin(&q.rudder),
            stern_plane: fin(&q.stern_plane),
            current_tilt: q.current_tilt,
        }
    }
}

impl InstanceGpu {
    /// The instance as the shader reads it (`inst.cast::<f32>()`), untraced.
    pub fn from_instance(inst: &Instance<f64>) -> Self {
        let i = inst.cast::<f32>();
        InstanceGpu {
            sample: i.sample,
            trace_slot: NONE_U32,
            trace_every: 0,
            vehicle: VehicleGpu::from_vehicle(&i.vehicle),
            eta0: i.eta0,
            nu0: i.nu0,
            disturbance: i
                .disturbance
                .channels
                .map(|c| DisturbanceChannelGpu::from_channel(&c)),
            sea: SeaGpu::from_params(&i.sea),
            law_draw: i.law_draw,
        }
    }
}

/// Why an [`OutcomeGpu`] cannot be read as an outcome.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UnpackError {
    #[error("the run has not ended (step {0})")]
    Running(u32),
    #[error("unknown status code {0}")]
    Status(u32),
    #[error("unknown divergence cause {0}")]
    Cause(u32),
}

fn opt(x: u32) -> Option<u32> {
    (x != NONE_U32).then_some(x)
}

impl OutcomeGpu {
    /// The accumulator the shader left.
    pub fn accumulator(&self) -> Accumulator<f32> {
        Accumulator {
            peak_ratio: self.peak_ratio,
            first_violation: self.first_violation.map(opt),
            outside_steps: self.outside_steps,
            last_outside_band: self.last_outside_band.map(opt),
            iae: self.iae,
            tau_peak: self.tau_peak,
            tau_sq: self.tau_sq,
            min_rho: self.min_rho,
            cmd_peak: self.cmd_peak,
            sat_steps: self.sat_steps,
            // The shader's `min_rho` is already of rho_e (it adds the stand-off).
            rho_d: 0.0,
            // A step still pending when the run ended is not integrated (`pend_*`).
            pending: Pending::none(),
            limit_peak: self.limit_peak,
            roll_peak: self.roll_peak,
        }
    }

    /// How the run ended.
    pub fn end(&self) -> Result<End, UnpackError> {
        Ok(match Status::from_code(self.status) {
            None if self.status == NONE_U32 => return Err(UnpackError::Running(self.k_end)),
            None => return Err(UnpackError::Status(self.status)),
            Some(Status::Ok) => End::Ok,
            Some(Status::BoundViolated) => End::BoundViolated,
            Some(Status::BarrierBreached) => End::Breach(self.detail),
            Some(Status::Diverged) => End::Diverged(
                DivergeCause::from_code(self.detail).ok_or(UnpackError::Cause(self.detail))?,
            ),
            Some(Status::InfeasibleAtT0) => End::Infeasible,
        })
    }

    /// The [`Outcome`], by `Accumulator::finish` exactly as `Simulation` finishes a CPU run: times
    /// in `f64` from step counts and the `f32` step widened (what the CPU `f32` path uses).
    pub fn to_outcome(&self, setup: &SetupGpu) -> Result<Outcome, UnpackError> {
        let end = self.end()?;
        let dt = setup.dt as f64;
        let event = opt(self.event_k).map(|k| (k as f64 + self.event_frac as f64) * dt);
        let mut o = self
            .accumulator()
            .finish(end, event, self.k_end, setup.steps, dt);
        if setup.six_dof_plant != 0 {
            o.peak_roll_rad = Some(self.roll_peak as f64);
        }
        Ok(o)
    }
}

/// A trace row from its [`TRACE_ROW`] floats (the order of `shaders/sim.wgsl` `write_trace_row`).
pub fn trace_row(r: &[f32]) -> TraceRow {
    let w = |a: usize, n: usize| -> Vec<f64> { r[a..a + n].iter().map(|&v| v as f64).collect() };
    let s = 1 + state::N_PAPER;
    TraceRow {
        t: r[0] as f64,
        state: std::array::from_fn(|i| {
            if i < state::N_PAPER {
                r[1 + i] as f64
            } else {
                r[TRACE_ROW_PAPER + i - state::N_PAPER] as f64
            }
        }),
        tau: w(s, 3).try_into().unwrap(),
        errors: w(s + 3, 3).try_into().unwrap(),
        beta: w(s + 6, 3).try_into().unwrap(),
        reference: w(s + 9, 3).try_into().unwrap(),
        disturbance: w(s + 12, DISTURBANCE_CHANNELS).try_into().unwrap(),
        tau_cmd: w(s + 12 + DISTURBANCE_CHANNELS, 3).try_into().unwrap(),
        errors_measured: w(s + 15 + DISTURBANCE_CHANNELS, 3).try_into().unwrap(),
        current: w(s + 18 + DISTURBANCE_CHANNELS, 3).try_into().unwrap(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{paper_instance, paper_setup};

    #[test]
    fn wgsl_types_of_the_shared_fields() {
        assert_eq!(wgsl_type("f32").as_deref(), Some("f32"));
        assert_eq!(
            wgsl_type("[SineGpu ; MAX_SINES]").as_deref(),
            Some("array<SineGpu, MAX_SINES>")
        );
        assert_eq!(
            wgsl_type("[f32; state :: N_PAPER]").as_deref(),
            Some("array<f32, STATE_N_PAPER>")
        );
        assert_eq!(
            wgsl_type("[DisturbanceChannelGpu; DISTURBANCE_CHANNELS]").as_deref(),
            Some("array<DisturbanceChannelGpu, DIST_CHANNELS>")
        );
        assert_eq!(wgsl_type("f64"), None);
        assert_eq!(wgsl_type("[f32; N_UNKNOWN]"), None);
        assert_eq!(wgsl_type("Vec<f32>"), None);
        // A struct is declared after every struct it contains.
        for (i, d) in STRUCTS.iter().enumerate() {
            for f in d.fields {
                for (j, e) in STRUCTS.iter().enumerate() {
                    if f.rust.contains(e.name) {
                        assert!(j < i, "{} uses {} before it is declared", d.name, e.name);
                    }
                }
            }
        }
        let w = wgsl_structs();
        assert!(w.contains("struct ControlGpu {\n    // Instances still running after the dispatch.\n    running: atomic<u32>,"), "{w}");
    }

    #[test]
    fn layouts_are_plain_words() {
        assert_eq!(std::mem::size_of::<SetupGpu>() % 4, 0);
        assert_eq!(std::mem::align_of::<SetupGpu>(), 4);
        assert_eq!(std::mem::align_of::<InstanceGpu>(), 4);
        assert_eq!(std::mem::align_of::<OutcomeGpu>(), 4);
        assert_eq!(TRACE_ROW_PAPER, 46);
        assert_eq!(TRACE_ROW, 51);
    }

    #[test]
    fn packers_round_like_the_f32_path() {
        let s = SetupGpu::from_setup(&paper_setup("tblf"));
        assert_eq!(s.dt, 0.01f32);
        assert_eq!(s.steps, 6000);
        assert_eq!(s.gains[1].k, 8.6f32);
        assert_eq!(s.has_barrier, 1);
        let i = InstanceGpu::from_instance(&paper_instance());
        assert_eq!(i.eta0[3], (-std::f64::consts::PI / 10.0) as f32);
        assert_eq!(i.trace_slot, NONE_U32);
        let bs = SetupGpu::from_setup(&paper_setup("backstepping"));
        assert_eq!(
            (bs.gains[0].k1, bs.has_barrier, bs.finite_time),
            (0.0, 0, 0)
        );
    }

    #[test]
    fn unpacker_is_accumulator_finish() {
        let mut o = OutcomeGpu::zeroed();
        o.status = NONE_U32;
        let s = SetupGpu::from_setup(&paper_setup("tblf"));
        assert!(matches!(o.to_outcome(&s), Err(UnpackError::Running(_))));
        o.status = Status::BarrierBreached.code();
        o.detail = 0b010;
        o.event_k = 10;
        o.event_frac = 0.5;
        o.k_end = 10;
        o.first_violation = [NONE_U32; 3];
        o.last_outside_band = [NONE_U32; 3];
        let out = o.to_outcome(&s).unwrap();
        let dt = 0.01f32 as f64;
        assert_eq!(out.status, Status::BarrierBreached);
        assert_eq!(out.event_time_s, Some(10.5 * dt));
        assert_eq!(out.channels[1].first_violation_s, Some(10.5 * dt));
        assert_eq!(out.channels[0].first_violation_s, None);
    }
}
