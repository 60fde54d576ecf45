//! The inputs a law file reads: one list, [`crate::law_inputs!`], with each input's name, unit and
//! meaning. The evaluator's input slots, the checker's names (and its did-you-mean), the generated
//! WGSL's and docs/laws.md's table all come from it, so that a new state of the model adds an
//! input in this one place.

/// Calls `$callback! { name: "unit", "meaning"; ... }` with every input, in slot order.
#[macro_export]
macro_rules! law_inputs {
    ($callback:ident) => {
        $callback! {
            x: "m", "measured north position (earth frame; after the sensors on the loop at sea)";
            y: "m", "measured east position";
            z: "m", "measured depth (z down)";
            theta: "rad", "measured pitch";
            psi: "rad", "measured heading (yaw)";
            u: "m/s", "measured surge velocity";
            v: "m/s", "measured sway velocity";
            w: "m/s", "measured heave velocity";
            q: "rad/s", "measured pitch rate";
            r: "rad/s", "measured yaw rate";
            x_d: "m", "reference position, north (docs/model.md sec. 2)";
            y_d: "m", "reference position, east";
            z_d: "m", "reference position, depth";
            x_d_dot: "m/s", "reference velocity, north";
            y_d_dot: "m/s", "reference velocity, east";
            z_d_dot: "m/s", "reference velocity, depth";
            x_d_ddot: "m/s^2", "reference acceleration, north";
            y_d_ddot: "m/s^2", "reference acceleration, east";
            z_d_ddot: "m/s^2", "reference acceleration, depth";
            x_e: "m", "body-frame tracking error, x (docs/model.md sec. 3; sign by the study's convention)";
            y_e: "m", "body-frame tracking error, y";
            z_e: "m", "body-frame tracking error, z";
            rho_e: "m", "range error rho_e = |(x_e, y_e, z_e)|";
            theta_e: "rad", "elevation error theta_e = atan2(z_e, |(x_e, y_e)|), in [-pi/2, pi/2]";
            psi_e: "rad", "azimuth error psi_e = atan2(y_e, x_e), in (-pi, pi]";
            g_rho: "1", "gain of u in rho_e' = g_rho u + R_rho (docs/model.md sec. 4)";
            g_theta: "1", "gain of q in theta_e' = g_theta q + R_theta";
            g_psi: "1", "gain of r in psi_e' = g_psi r + R_psi";
            r_rho: "m/s", "remainder R_rho of rho_e'";
            r_theta: "rad/s", "remainder R_theta of theta_e'";
            r_psi: "rad/s", "remainder R_psi of psi_e'";
            beta_u: "m", "funnel bound of rho_e (docs/model.md sec. 5)";
            beta_q: "rad", "funnel bound of theta_e";
            beta_r: "rad", "funnel bound of psi_e";
            beta_u_dot: "m/s", "rate of beta_u";
            beta_q_dot: "rad/s", "rate of beta_q";
            beta_r_dot: "rad/s", "rate of beta_r";
            m11: "kg", "nominal surge mass (with added mass): the model the controller believes in";
            m22: "kg", "nominal sway mass";
            m33: "kg", "nominal heave mass";
            m55: "kg m^2", "nominal pitch inertia";
            m66: "kg m^2", "nominal yaw inertia";
            d11: "kg/s", "nominal linear surge damping";
            d22: "kg/s", "nominal linear sway damping";
            d33: "kg/s", "nominal linear heave damping";
            d55: "kg m^2/s", "nominal linear pitch damping";
            d66: "kg m^2/s", "nominal linear yaw damping";
            rho_g_gml: "N m", "nominal restoring coefficient rho g nabla GM_L";
            f_u: "m/s^2", "nominal drift of u' (docs/model.md sec. 1, Vehicle::drift_actuated_at)";
            f_q: "rad/s^2", "nominal drift of q'";
            f_r: "rad/s^2", "nominal drift of r'";
            tau_u_min: "N", "lowest surge force the actuators deliver at this speed (-inf without [actuators])";
            tau_u_max: "N", "highest surge force the actuators deliver at this speed (+inf without [actuators])";
            tau_q_min: "N m", "lowest pitch moment delivered (-inf without [actuators])";
            tau_q_max: "N m", "highest pitch moment delivered (+inf without [actuators])";
            tau_r_min: "N m", "lowest yaw moment delivered (-inf without [actuators])";
            tau_r_max: "N m", "highest yaw moment delivered (+inf without [actuators])";
            t: "s", "time";
            dt: "s", "the control sample period on a sampled loop; the RK4 step on the continuous loop";
            phi: "rad", "roll of the 6-DOF plant (its true value: the sensors measure no roll; 0 for the 5-DOF plant)";
            p: "rad/s", "roll rate of the 6-DOF plant (true; 0 for the 5-DOF plant)";
        }
    };
}

/// One input of a law file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputDef {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
}

macro_rules! input_table {
    ($($name:ident: $unit:expr, $doc:expr;)*) => {
        /// Every input, in slot order.
        pub const INPUTS: &[InputDef] = &[$(InputDef { name: stringify!($name), unit: $unit, doc: $doc }),*];

        /// Slot indices of the inputs, by name.
        #[allow(non_upper_case_globals)]
        pub mod slot {
            input_table!(@slot 0usize; $($name)*);
        }
    };
    (@slot $i:expr; $first:ident $($rest:ident)*) => {
        pub const $first: usize = $i;
        input_table!(@slot $i + 1usize; $($rest)*);
    };
    (@slot $i:expr;) => {};
}

law_inputs!(input_table);

/// Number of inputs.
pub const N_INPUTS: usize = INPUTS.len();

/// The slot of input `name`.
pub fn input_slot(name: &str) -> Option<usize> {
    INPUTS.iter().position(|d| d.name == name)
}

/// The outputs a law must set, in the order of the plant's inputs.
pub const OUTPUTS: [&str; 3] = ["tau_u", "tau_q", "tau_r"];

/// The channels a `breach` condition names, in the order of the funnels.
pub const CHANNELS: [&str; 3] = ["rho", "theta", "psi"];

/// The units of [`OUTPUTS`].
pub const OUTPUT_UNITS: [&str; 3] = ["N", "N m", "N m"];

/// The most parameters a law may have.
pub const MAX_PARAMS: usize = 32;

/// The most law parameters a study may draw in `[uncertainty]`, over all its law-file
/// controllers: each drawn parameter has a slot of [`crate::sim::Instance::law_draw`].
pub const MAX_LAW_DRAWS: usize = 8;

/// `LawRef::drawn` of a parameter that is not drawn (the controller's value for every instance).
pub const NO_DRAW: u8 = u8::MAX;

/// The most states a law may have: the controller's slots of the augmented state
/// (`sim::state::ALPHA_C ..`, 9).
pub const MAX_STATES: usize = 9;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_follow_the_list_and_names_are_unique() {
        for (i, d) in INPUTS.iter().enumerate() {
            assert_eq!(input_slot(d.name), Some(i), "{}", d.name);
            assert!(!d.unit.is_empty() && !d.doc.is_empty(), "{}", d.name);
        }
        assert_eq!(slot::x, 0);
        assert_eq!(slot::p, N_INPUTS - 1);
        assert_eq!(INPUTS[slot::beta_q_dot].name, "beta_q_dot");
        assert!(OUTPUTS.iter().all(|o| input_slot(o).is_none()));
        // The checked law keeps the inputs it reads as bits of a u64.
        const { assert!(N_INPUTS <= 64) };
    }

    /// docs/laws.md's table of inputs is this list: a row for every input, with its unit and
    /// meaning, in slot order.
    #[test]
    fn the_docs_list_every_input() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/laws.md"))
            .expect("docs/laws.md");
        let mut at = 0;
        for d in INPUTS {
            let row = format!("| `{}` | {} | {} |", d.name, d.unit, d.doc);
            let i = doc[at..]
                .find(&row)
                .unwrap_or_else(|| panic!("docs/laws.md lacks, in order: {row}"));
            at += i + row.len();
        }
    }
}
