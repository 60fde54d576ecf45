//! The names shared by every table and page: the three error channels (rho, theta, psi) of the
//! tracking errors and their funnels, and the three inputs (tau_u, tau_q, tau_r). One enum each,
//! in the order of [`crate::sim::Outcome::channels`] and [`crate::sim::Outcome::inputs`].
//!
//! (The five disturbance channels u, v, w, q, r are another thing:
//! [`crate::model::disturbance::CHANNEL_NAMES`].)

/// An error channel: the range error `rho_e` and the two angle errors `theta_e`, `psi_e`, each
/// with its prescribed-performance funnel `beta`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ErrorChannel {
    Rho,
    Theta,
    Psi,
}

impl ErrorChannel {
    /// The channels in the order of the outcome and trace arrays.
    pub const ALL: [ErrorChannel; 3] = [ErrorChannel::Rho, ErrorChannel::Theta, ErrorChannel::Psi];

    /// The index in [`ErrorChannel::ALL`] (and in `Outcome::channels`, `TraceRow::errors`).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The plain name used in column names: `rho`, `theta`, `psi`.
    pub const fn name(self) -> &'static str {
        match self {
            ErrorChannel::Rho => "rho",
            ErrorChannel::Theta => "theta",
            ErrorChannel::Psi => "psi",
        }
    }

    /// The error's symbol for pages: `ρ_e`, `θ_e`, `ψ_e`.
    pub const fn symbol(self) -> &'static str {
        match self {
            ErrorChannel::Rho => "ρ_e",
            ErrorChannel::Theta => "θ_e",
            ErrorChannel::Psi => "ψ_e",
        }
    }

    /// The error's unit: metres for the range, radians for the angles.
    pub const fn unit(self) -> &'static str {
        match self {
            ErrorChannel::Rho => "m",
            ErrorChannel::Theta | ErrorChannel::Psi => "rad",
        }
    }

    /// The symbol of the channel's funnel bound: `β_u`, `β_q`, `β_r`.
    pub const fn funnel_symbol(self) -> &'static str {
        match self {
            ErrorChannel::Rho => "β_u",
            ErrorChannel::Theta => "β_q",
            ErrorChannel::Psi => "β_r",
        }
    }
}

/// A channel by its index (panics out of range, as indexing `ALL` would).
impl From<usize> for ErrorChannel {
    fn from(i: usize) -> Self {
        ErrorChannel::ALL[i]
    }
}

/// A control input: surge force `tau_u`, pitch moment `tau_q`, yaw moment `tau_r`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Input {
    TauU,
    TauQ,
    TauR,
}

impl Input {
    /// The inputs in the order of the outcome and trace arrays.
    pub const ALL: [Input; 3] = [Input::TauU, Input::TauQ, Input::TauR];

    /// The index in [`Input::ALL`] (and in `Outcome::inputs`, `TraceRow::tau`).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The plain name used in column names: `tau_u`, `tau_q`, `tau_r`.
    pub const fn name(self) -> &'static str {
        match self {
            Input::TauU => "tau_u",
            Input::TauQ => "tau_q",
            Input::TauR => "tau_r",
        }
    }

    /// The symbol for pages: `τ_u`, `τ_q`, `τ_r`.
    pub const fn symbol(self) -> &'static str {
        match self {
            Input::TauU => "τ_u",
            Input::TauQ => "τ_q",
            Input::TauR => "τ_r",
        }
    }

    /// The unit: newtons for the force, newton metres for the moments.
    pub const fn unit(self) -> &'static str {
        match self {
            Input::TauU => "N",
            Input::TauQ | Input::TauR => "N m",
        }
    }
}

/// An input by its index (panics out of range, as indexing `ALL` would).
impl From<usize> for Input {
    fn from(i: usize) -> Self {
        Input::ALL[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_are_positions() {
        for (i, c) in ErrorChannel::ALL.into_iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(ErrorChannel::from(i), c);
        }
        for (i, c) in Input::ALL.into_iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(Input::from(i), c);
        }
    }

    /// The error names are the trace's error columns without `_e`.
    #[test]
    fn names_match_the_trace_columns() {
        let cols = crate::output::traces::TRACE_COLUMNS;
        for c in ErrorChannel::ALL {
            assert!(cols.contains(&format!("{}_e", c.name()).as_str()));
        }
        for i in Input::ALL {
            assert!(cols.contains(&i.name()));
        }
    }
}
