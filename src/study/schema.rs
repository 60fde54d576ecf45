//! The study file exactly as written: every key optional (defaults are filled by
//! [`super::resolve`]), unknown keys rejected. `studies/README.md` documents every key.

use serde::{Deserialize, Serialize};

use super::Design;
use crate::control::Barrier;
use crate::model::Convention;

/// The whole file.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub study: Option<StudySection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<VehicleSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<DisturbanceSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub funnel: Option<FunnelSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<LimitsSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controller: Option<Vec<ControllerSection>>,
    /// Walked by hand (from the spanned document) so that nested and quoted dotted names both
    /// work and every entry keeps its position.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<toml::Table>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub requirements: Option<RequirementsSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub output: Option<OutputSection>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensitivity: Option<SensitivitySection>,
    /// The loop at sea (walked by `study::sea` against the one field list `sea_fields!`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actuators: Option<toml::Table>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub control: Option<toml::Table>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sensors: Option<toml::Table>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current: Option<toml::Table>,
    /// `[sweep]` (walked by `study::sweep` from the spanned document).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sweep: Option<toml::Table>,
    /// `[tune]` (walked by `study::tune` from the spanned document).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tune: Option<toml::Table>,
    /// `[[correlation]]` blocks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub correlation: Option<Vec<CorrelationSection>>,
}

/// One `[[correlation]]` block: quantities of `[uncertainty]` and their correlation matrix.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CorrelationSection {
    pub quantities: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
    /// `"spearman"` (default) or `"normal_scores"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kind: Option<super::CorrelationKind>,
}

/// A study seed: a TOML integer (0 ..= 2^63-1) or a string of decimal digits (any `u64`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seed(pub u64);

impl Serialize for Seed {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if self.0 <= i64::MAX as u64 {
            s.serialize_i64(self.0 as i64)
        } else {
            s.serialize_str(&self.0.to_string())
        }
    }
}

impl<'de> Deserialize<'de> for Seed {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Seed;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a non-negative integer seed (or a string of digits for seeds above 2^63-1)",
                )
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Seed, E> {
                u64::try_from(v)
                    .map(Seed)
                    .map_err(|_| E::invalid_value(serde::de::Unexpected::Signed(v), &self))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Seed, E> {
                Ok(Seed(v))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Seed, E> {
                v.trim()
                    .parse::<u64>()
                    .map(Seed)
                    .map_err(|_| E::invalid_value(serde::de::Unexpected::Str(v), &self))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StudySection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<Seed>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub samples: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub horizon_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub design: Option<Design>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub convention: Option<Convention>,
}

macro_rules! define_vehicle_section {
    ($($f:ident : $unit:literal, $sign:ident, $doc:literal;)*) => {
        /// The `[vehicle]` table: any of the vehicle's parameters (the fields of
        /// [`crate::vehicle_fields`]), the others taken from the paper's vehicle.
        #[derive(Debug, Clone, Default, Deserialize, Serialize)]
        #[serde(deny_unknown_fields)]
        pub struct VehicleSection {
            /// The plant: `"paper_5dof"` (default) or `"six_dof"`.
            #[serde(skip_serializing_if = "Option::is_none")]
            pub model: Option<String>,
            /// `[vehicle.six_dof]`: the 6-DOF plant's coefficients (walked by `study::six_dof`).
            #[serde(skip_serializing_if = "Option::is_none")]
            pub six_dof: Option<toml::Table>,
            $(
                #[doc = concat!($doc, " [", $unit, "]")]
                #[serde(skip_serializing_if = "Option::is_none")]
                pub $f: Option<f64>,
            )*
        }

        impl VehicleSection {
            /// The fields in the order of `VEHICLE_PARAMS`.
            pub fn to_array(&self) -> [Option<f64>; crate::model::VEHICLE_N] {
                [$(self.$f),*]
            }

            pub fn from_array(a: [f64; crate::model::VEHICLE_N]) -> Self {
                let [$($f),*] = a;
                VehicleSection { model: None, six_dof: None, $($f: Some($f)),* }
            }
        }
    };
}

crate::vehicle_fields!(define_vehicle_section);

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<f64>,
}

impl InitialSection {
    /// In the order of `INITIAL_NAMES`.
    pub fn to_array(&self) -> [Option<f64>; 10] {
        [
            self.x, self.y, self.z, self.theta, self.psi, self.u, self.v, self.w, self.q, self.r,
        ]
    }

    pub fn from_array(a: [f64; 10]) -> Self {
        let s = Some;
        InitialSection {
            x: s(a[0]),
            y: s(a[1]),
            z: s(a[2]),
            theta: s(a[3]),
            psi: s(a[4]),
            u: s(a[5]),
            v: s(a[6]),
            w: s(a[7]),
            q: s(a[8]),
            r: s(a[9]),
        }
    }
}

/// One sinusoid `amp sin(freq t + phase)`.
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SineSpec {
    pub amp: f64,
    /// rad/s.
    pub freq: f64,
    /// rad, default 0.
    #[serde(default)]
    pub phase: f64,
}

/// One reference axis: `offset + slope t + sum sines`.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SignalSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sines: Option<Vec<SineSpec>>,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub x: Option<SignalSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y: Option<SignalSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub z: Option<SignalSpec>,
}

/// One disturbance channel.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bias: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sines: Option<Vec<SineSpec>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gm_sigma: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gm_tau_s: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSection {
    /// Applies to every channel; the per-channel tables take precedence.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub all: Option<ChannelSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub u: Option<ChannelSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v: Option<ChannelSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w: Option<ChannelSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<ChannelSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<ChannelSpec>,
}

impl DisturbanceSection {
    pub fn channels(&self) -> [&Option<ChannelSpec>; 5] {
        [&self.u, &self.v, &self.w, &self.q, &self.r]
    }
}

#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FunnelSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta_0: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub beta_inf: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settle_band: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FunnelSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rho: Option<FunnelSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta: Option<FunnelSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi: Option<FunnelSpec>,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_position_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_speed_mps: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_rate_radps: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_pitch_rad: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_roll_rad: Option<f64>,
}

/// Overrides of `ChannelGains` fields.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GainsSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kc: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kc1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kappa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kappa1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_lambda: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_lambda1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_h: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_h1: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub l: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mlp_b: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eps: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lambda0: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub h0: Option<f64>,
}

/// Names of the `ChannelGains` fields, in the order of [`GainsSpec::fields`].
pub const GAIN_NAMES: [&str; 15] = [
    "k",
    "k1",
    "kc",
    "kc1",
    "kappa",
    "kappa1",
    "k_lambda",
    "k_lambda1",
    "k_h",
    "k_h1",
    "l",
    "mlp_b",
    "eps",
    "lambda0",
    "h0",
];

impl GainsSpec {
    pub fn fields(&self) -> [Option<f64>; 15] {
        [
            self.k,
            self.k1,
            self.kc,
            self.kc1,
            self.kappa,
            self.kappa1,
            self.k_lambda,
            self.k_lambda1,
            self.k_h,
            self.k_h1,
            self.l,
            self.mlp_b,
            self.eps,
            self.lambda0,
            self.h0,
        ]
    }

    pub fn from_gains(g: &crate::control::ChannelGains<f64>) -> Self {
        let a = gains_to_array(g);
        let s = Some;
        GainsSpec {
            k: s(a[0]),
            k1: s(a[1]),
            kc: s(a[2]),
            kc1: s(a[3]),
            kappa: s(a[4]),
            kappa1: s(a[5]),
            k_lambda: s(a[6]),
            k_lambda1: s(a[7]),
            k_h: s(a[8]),
            k_h1: s(a[9]),
            l: s(a[10]),
            mlp_b: s(a[11]),
            eps: s(a[12]),
            lambda0: s(a[13]),
            h0: s(a[14]),
        }
    }
}

/// `ChannelGains` fields in the order of [`GAIN_NAMES`].
pub fn gains_to_array(g: &crate::control::ChannelGains<f64>) -> [f64; 15] {
    [
        g.k,
        g.k1,
        g.kc,
        g.kc1,
        g.kappa,
        g.kappa1,
        g.k_lambda,
        g.k_lambda1,
        g.k_h,
        g.k_h1,
        g.l,
        g.mlp_b,
        g.eps,
        g.lambda0,
        g.h0,
    ]
}

/// The inverse of [`gains_to_array`].
pub fn gains_from_array(a: [f64; 15]) -> crate::control::ChannelGains<f64> {
    crate::control::ChannelGains {
        k: a[0],
        k1: a[1],
        kc: a[2],
        kc1: a[3],
        kappa: a[4],
        kappa1: a[5],
        k_lambda: a[6],
        k_lambda1: a[7],
        k_h: a[8],
        k_h1: a[9],
        l: a[10],
        mlp_b: a[11],
        eps: a[12],
        lambda0: a[13],
        h0: a[14],
    }
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RbfSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub levels: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// A preset's name; empty for a law-file controller.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub preset: String,
    /// A law file (docs/laws.md), relative to the study file or absolute, instead of a preset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law: Option<String>,
    /// The text of the law file that ran (written in study.resolved.toml; when present it is
    /// used instead of reading `law`, so that a run is reproducible without the file).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law_source: Option<String>,
    /// Values of the law's parameters (`controller.<name>.params.<param>`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub params: Option<std::collections::BTreeMap<String, f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub barrier: Option<Barrier>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub finite_time: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mlp: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nominal_compensation: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exact_e1: Option<bool>,
    /// Stand-off `rho_d` [m] of the rho channel (ours; default 0, the paper's law).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rho_standoff_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub open_loop_tau: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gains: Option<GainsSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rho: Option<GainsSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta: Option<GainsSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi: Option<GainsSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rbf: Option<RbfSpec>,
    /// The guidance and autopilot gains of the preset `los_pid`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub los_pid: Option<LosPidSpec>,
}

/// The keys of `[controller.los_pid]` (a `los_pid` controller's parameters, for hints).
pub const LOS_PID_KEYS: [&str; 14] = [
    "lookahead_m",
    "approach_speed_mps",
    "max_pitch_rad",
    "kp_u",
    "ki_u",
    "tt_u_s",
    "kp_theta",
    "ki_theta",
    "kd_theta",
    "tt_theta_s",
    "kp_psi",
    "ki_psi",
    "kd_psi",
    "tt_psi_s",
];

/// The keys of a `[[controller]]` table that only the pattern law (the presets `tblf`,
/// `log_blf`, `ft_quadratic`, `backstepping`) has: refused for `los_pid` and `open_loop`.
pub const PATTERN_ONLY_KEYS: [&str; 11] = [
    "barrier",
    "finite_time",
    "mlp",
    "nominal_compensation",
    "exact_e1",
    "rho_standoff_m",
    "gains",
    "rho",
    "theta",
    "psi",
    "rbf",
];

impl ControllerSection {
    /// The keys of [`PATTERN_ONLY_KEYS`] this table gives.
    pub fn pattern_keys_given(&self) -> Vec<&'static str> {
        let given = [
            self.barrier.is_some(),
            self.finite_time.is_some(),
            self.mlp.is_some(),
            self.nominal_compensation.is_some(),
            self.exact_e1.is_some(),
            self.rho_standoff_m.is_some(),
            self.gains.is_some(),
            self.rho.is_some(),
            self.theta.is_some(),
            self.psi.is_some(),
            self.rbf.is_some(),
        ];
        PATTERN_ONLY_KEYS
            .iter()
            .zip(given)
            .filter(|(_, g)| *g)
            .map(|(k, _)| *k)
            .collect()
    }
}

/// Overrides of the `los_pid` preset's parameters (`[controller.los_pid]`, studies/README.md).
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LosPidSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lookahead_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub approach_speed_mps: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_pitch_rad: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tt_u_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp_theta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki_theta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd_theta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tt_theta_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kp_psi: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ki_psi: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kd_psi: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tt_psi_s: Option<f64>,
}

impl LosPidSpec {
    /// Every key given here written into `g`.
    pub fn apply(&self, g: &mut crate::control::LosPid<f64>) {
        let set = |dst: &mut f64, src: Option<f64>| {
            if let Some(x) = src {
                *dst = x;
            }
        };
        set(&mut g.lookahead_m, self.lookahead_m);
        set(&mut g.approach_speed_mps, self.approach_speed_mps);
        set(&mut g.max_pitch_rad, self.max_pitch_rad);
        let [u, q, r] = &mut g.loops;
        set(&mut u.kp, self.kp_u);
        set(&mut u.ki, self.ki_u);
        set(&mut u.tt_s, self.tt_u_s);
        set(&mut q.kp, self.kp_theta);
        set(&mut q.ki, self.ki_theta);
        set(&mut q.kd, self.kd_theta);
        set(&mut q.tt_s, self.tt_theta_s);
        set(&mut r.kp, self.kp_psi);
        set(&mut r.ki, self.ki_psi);
        set(&mut r.kd, self.kd_psi);
        set(&mut r.tt_s, self.tt_psi_s);
    }

    /// Every parameter of `g` as a key (the resolved file).
    pub fn from_law(g: &crate::control::LosPid<f64>) -> Self {
        let [u, q, r] = g.loops;
        LosPidSpec {
            lookahead_m: Some(g.lookahead_m),
            approach_speed_mps: Some(g.approach_speed_mps),
            max_pitch_rad: Some(g.max_pitch_rad),
            kp_u: Some(u.kp),
            ki_u: Some(u.ki),
            tt_u_s: Some(u.tt_s),
            kp_theta: Some(q.kp),
            ki_theta: Some(q.ki),
            kd_theta: Some(q.kd),
            tt_theta_s: Some(q.tt_s),
            kp_psi: Some(r.kp),
            ki_psi: Some(r.ki),
            kd_psi: Some(r.kd),
            tt_psi_s: Some(r.tt_s),
        }
    }
}

/// Per-channel settling requirements.
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SettlingSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rho: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub theta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psi: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RequirementsSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_p_leave_funnel: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_p_breach_or_diverge: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sequential: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_settling_p95_s: Option<SettlingSpec>,
    /// Per channel: the 95th percentile of the settling time [s] must be below this, shown at the
    /// study's confidence by an order statistic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_settling_p95_bound_s: Option<SettlingSpec>,
    /// Per channel: the 95th percentile of the IAE (integral of |error|) must be below this,
    /// shown at the study's confidence by an order statistic.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_iae_p95: Option<SettlingSpec>,
    /// Per input: the 95th percentile of the peak |input| the plant received [N, N m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_peak_input_p95: Option<InputLimitSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub controllers: Option<Vec<String>>,
}

/// A limit per input (`tau_u` [N], `tau_q`, `tau_r` [N m]).
#[derive(Debug, Clone, Copy, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InputLimitSpec {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_q: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tau_r: Option<f64>,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_samples: Option<Vec<u32>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trace_interval_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub worst_cases: Option<u32>,
}

/// `[sensitivity]`: how the sensitivity of the metrics to the quantities is measured.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivitySection {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub method: Option<super::SensitivityMethod>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n_base: Option<u64>,
}

/// A distribution as written: the mean / mu / value may be left out (then taken from the
/// quantity's nominal value).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "dist", rename_all = "snake_case", deny_unknown_fields)]
pub enum DistSpec {
    Fixed {
        #[serde(skip_serializing_if = "Option::is_none")]
        value: Option<f64>,
    },
    Uniform {
        low: f64,
        high: f64,
    },
    UniformPct {
        pct: f64,
    },
    Normal {
        #[serde(skip_serializing_if = "Option::is_none")]
        mean: Option<f64>,
        std: f64,
    },
    TruncatedNormal {
        #[serde(skip_serializing_if = "Option::is_none")]
        mean: Option<f64>,
        std: f64,
        low: f64,
        high: f64,
    },
    LogNormal {
        #[serde(skip_serializing_if = "Option::is_none")]
        mu: Option<f64>,
        sigma: f64,
    },
}

/// The distribution kinds, for "did you mean".
pub const DIST_KINDS: [&str; 6] = [
    "fixed",
    "uniform",
    "uniform_pct",
    "normal",
    "truncated_normal",
    "log_normal",
];
